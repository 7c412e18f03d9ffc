"""The paper's quadrotor, eq. (49), integrated by fixed-step RK4 in plain floats.

Frames: world NWU (z up), body FLU, ZYX Euler ``(φ, θ, ψ)`` (mavshared/frames.py).
State: ``x y z ẋ ẏ ż φ θ ψ φ̇ θ̇ ψ̇``; rotor speeds ``ω_1..ω_n`` are kept apart
because their lag is linear with a held command and is solved exactly within a
step (sim/rotors.py), so RK4 sees the thrust and torques as known functions of
time at its stage times t0, t0 + h/2, t0 + h. Eq. (49) as printed, with:

* translational drag linear, ``−ϑ_x/m ẋ``;
* rotational drag ``−ϑ_φ/J_xx φ̇|φ̇|`` (form ``abs``, default) or ``−ϑ_φ/J_xx φ̇²``
  (form ``square``, as printed; anti-dissipative for negative rates);
* ``Ω_r = Σ −spin_i ω_i`` (vehicle-file definition);
* ``D_x..D_ψ`` accelerations added as eq. (49) adds them, held over the step;
* wind, payload and motor changes arrive through ``DisturbanceSet.apply``
  (sim/disturbances.py): the wind's drag inside ``D`` (:meth:`Quadrotor.air_drag`),
  mass/inertia (:meth:`set_mass_properties`), motor efficiency
  (:meth:`set_rotor_efficiency`).

ψ is not wrapped (eq. 49 has no angle dependence in its rotational part).
docs/model.md gives the equations, the choices and the measured accuracy.
"""

from __future__ import annotations

import dataclasses
import math
from array import array
from collections.abc import Sequence

import cython
from cython.cimports.libc.math import cos, fabs, isfinite, sin

from sim.rotors import hover_speeds, lag_factor, make_wrench
from sim.vehicle import VehicleParams

if cython.compiled:  # C-level calls (sim/rotors.pxd, mavshared/frames.pxd)
    from cython.cimports.mavshared.frames import euler_rates_to_body_rates
    from cython.cimports.sim.rotors import RotorWrench
else:
    from mavshared.frames import euler_rates_to_body_rates
    from sim.rotors import RotorWrench

Vec3 = tuple[float, float, float]
_ZERO6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
MAX_DT = 1e-3  # s: the 100 rad/s scenario disturbances need a step of 1 ms or less


@cython.cclass
class Quadrotor:
    """Rigid body of eq. (49) with rotors and motors; ``step`` advances it by ``dt``."""

    # public to Python where sim/model.pxd says so (the declarations compiled callers cimport)
    params: object
    nominal: object  # the vehicle file's values
    disturbance: tuple
    wind: tuple  # air velocity, world NWU
    efficiency: tuple
    nan_commands: cython.long
    ground_z: object  # float or None
    on_ground: cython.bint
    # x y z ẋ ẏ ż φ θ ψ φ̇ θ̇ ψ̇ as C doubles (the ``state`` property's values), read in place
    # by compiled callers (sim/model.pxd); the rotor speeds, commands and a step's
    # commanded and half-step speeds beside them, one array('d') each
    x: cython.double[::1]
    _w: cython.double[::1]  # rotor speeds ω_i
    _u: cython.double[::1]  # motor commands in [0, 1]
    _wc: cython.double[::1]  # this step's ω_c
    _wh: cython.double[::1]  # ω at t0 + h/2
    _dead: object  # list of bools (failed motors: command reads 0) or None
    _wrench: RotorWrench
    _c: Eq49
    _span: cython.double
    _wmin: cython.double
    _lagged: cython.bint  # τ_m > 0
    _n: cython.Py_ssize_t
    _dt: cython.double
    _t: cython.double
    _t_ref: cython.double
    _k: cython.long
    _e_half: cython.double
    _e_full: cython.double

    def __init__(
        self,
        params: VehicleParams,
        pos: Sequence[float] = (0.0, 0.0, 0.0),
        vel: Sequence[float] = (0.0, 0.0, 0.0),
        euler: Sequence[float] = (0.0, 0.0, 0.0),
        euler_rate: Sequence[float] = (0.0, 0.0, 0.0),
        rotor_speeds: Sequence[float] | None = None,
    ) -> None:
        self.params = params
        p = params
        self._t = 0.0
        state = [float(v) for v in (*pos, *vel, *euler, *euler_rate)]
        if len(state) != 12:
            raise ValueError("pos, vel, euler and euler_rate take 3 values each")
        self.x = array("d", state)
        n = len(p.rotors)
        speeds = hover_speeds(p) if rotor_speeds is None else [float(w) for w in rotor_speeds]
        if len(speeds) != n:
            raise ValueError(f"rotor_speeds takes {n} values, got {len(speeds)}")
        w = [min(max(p.omega_min, w), p.omega_max) for w in speeds]
        span = p.omega_max - p.omega_min
        self._w = array("d", w)
        self._u = array("d", [(wi - p.omega_min) / span for wi in w])
        self._wc, self._wh = array("d", w), array("d", w)
        self.disturbance = _ZERO6
        # The world's changes (sim/disturbances.py DisturbanceSet.apply): the vehicle file's
        # values, the air's velocity (world NWU; its drag enters D), motor efficiencies.
        self.nominal = params
        self.wind = (0.0, 0.0, 0.0)
        self.efficiency = (1.0,) * n
        self._dead = None
        self.nan_commands = 0  # NaN motor commands seen (each read as 0, motor off)
        # Flat ground at world z = ground_z (None: eq. 49 free flight, the paper's model).
        self.ground_z = None
        self.on_ground = False
        self._wrench = make_wrench(p)
        self._span = span
        self._wmin = p.omega_min
        self._lagged = p.time_constant > 0.0
        self._n = n
        self._dt = -1.0
        self._t_ref, self._k = 0.0, 0
        self._e_half = self._e_full = 0.0
        self._c = Eq49(p)

    # --- integration ------------------------------------------------------------

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def step(self, dt: cython.double, motor_cmd: Sequence[float],
             disturbance: Sequence[float]) -> None:
        """Advance by ``dt`` (≤ 1 ms) with motor commands in [0, 1] and ``D_x..D_ψ`` held."""
        if dt != self._dt:
            self._set_dt(dt)
        if len(motor_cmd) != self._n:
            raise ValueError(f"motor_cmd takes {self._n} values, got {len(motor_cmd)}")
        dead = self._dead
        wmin: cython.double = self._wmin
        span: cython.double = self._span
        eh: cython.double = self._e_half
        ef: cython.double = self._e_full
        u: cython.double
        w: cython.double
        c: cython.double
        i: cython.Py_ssize_t
        dist = tuple(disturbance)
        if len(dist) != 6:
            raise ValueError(f"disturbance takes 6 values D_x..D_ψ, got {len(dist)}")
        w0: cython.double[::1] = self._w
        wc: cython.double[::1] = self._wc
        wh: cython.double[::1] = self._wh
        cu: cython.double[::1] = self._u
        for i in range(self._n):
            u = 0.0 if dead is not None and dead[i] else motor_cmd[i]
            if not 0.0 <= u <= 1.0:  # rotors.clip_command, inlined; NaN reads as 0
                if u != u:
                    self.nan_commands += 1
                u = 1.0 if u > 1.0 else 0.0
            c = wmin + u * span
            cu[i] = u
            wc[i] = c
            wh[i] = c + (w0[i] - c) * eh
        wrench: RotorWrench = self._wrench
        u0: tuple[cython.double, cython.double, cython.double, cython.double, cython.double]
        u0 = wrench.of_speeds(w0 if self._lagged else wc)
        for i in range(self._n):  # ω at t0 + h: the rotor speeds from now on
            w = w0[i]
            c = wc[i]
            w0[i] = c + (w - c) * ef
        self._c.hold(dist)
        try:
            self._c.rk4(self.x, dt, u0, wrench.of_speeds(wh), wrench.of_speeds(w0))
        except (ValueError, OverflowError):  # plain Python's math, where C's gives inf or NaN
            for i in range(12):
                self.x[i] = math.nan  # the same state either way: not finite (:meth:`finite`)
        self.disturbance = dist
        if self.ground_z is not None:
            self._contact(self.ground_z)
        self._k += 1
        self._t = self._t_ref + self._k * dt  # no drift from summing dt 80,000 times

    def _contact(self, z0: float) -> None:
        """Ground contact (not in eq. 49): no sinking below ``z0``; resting flat when pressed.

        A SITL vehicle must sit on the ground while disarmed, take off and land.
        Touching down stops the descent; while the thrust cannot lift the
        vehicle it rests level (friction stops it, the landing gear levels it,
        ψ kept) and :meth:`accel` reports the ground's reaction (zero acceleration).
        """
        s: cython.double[::1] = self.x
        if s[2] > z0:
            self.on_ground = False
            return
        s[2] = z0
        s[5] = max(s[5], 0.0)
        self.on_ground = False
        if self._free_acc6()[2] <= 0.0:
            self.on_ground = True
            s[3] = s[4] = s[5] = s[6] = s[7] = s[9] = s[10] = s[11] = 0.0

    def _set_dt(self, dt: float) -> None:
        if not 0.0 < dt <= MAX_DT * (1 + 1e-9):
            raise ValueError(f"dt must be in (0, {MAX_DT}] s, got {dt!r}")
        tau = self.params.time_constant
        self._dt = dt
        self._t_ref, self._k = self._t, 0
        self._e_half = lag_factor(0.5 * dt, tau)
        self._e_full = lag_factor(dt, tau)

    # --- the world's changes (sim/events.py, sim/wind.py) -------------------------

    def set_mass_properties(self, mass: float, inertia: Sequence[float]) -> None:
        """New mass and ``(J_xx, J_yy, J_zz)`` from now on (payload drop): eq. (49)'s constants."""
        jxx, jyy, jzz = (float(v) for v in inertia)
        p = self.params
        if (mass, jxx, jyy, jzz) == (p.mass, p.Jxx, p.Jyy, p.Jzz):
            return
        if mass <= 0.0 or min(jxx, jyy, jzz) <= 0.0:
            raise ValueError(f"mass and inertia must stay > 0, got {mass}, {(jxx, jyy, jzz)}")
        self.params = dataclasses.replace(p, mass=float(mass), Jxx=jxx, Jyy=jyy, Jzz=jzz)
        self._c = Eq49(self.params)

    def set_rotor_efficiency(self, efficiency: Sequence[float]) -> None:
        """Per-rotor thrust/torque factors (motor degradation); 0 = failed, rotor spins down."""
        eff = tuple(float(e) for e in efficiency)
        if eff == self.efficiency:
            return
        self._wrench = make_wrench(self.params, eff)
        self.efficiency = eff
        self._dead = [e == 0.0 for e in eff] if 0.0 in eff else None

    def air_drag(self, wind: Sequence[float]) -> Vec3:
        """``ϑ/m w``: eq. (49)'s linear drag on the airspeed ``v − w`` is ``−ϑ/m v`` plus this."""
        c = self._c
        return c.kx * wind[0], c.ky * wind[1], c.kz * wind[2]

    @property
    def t(self) -> float:
        """Simulated time, s."""
        return self._t

    @t.setter
    def t(self, value: float) -> None:
        self._t = self._t_ref = float(value)
        self._k = 0

    @property
    def state(self) -> list[float]:
        """``[x, y, z, ẋ, ẏ, ż, φ, θ, ψ, φ̇, θ̇, ψ̇]`` (a new list: the model's values now)."""
        return _floats(self.x, 12)

    @state.setter
    def state(self, values: Sequence[float]) -> None:
        v = [float(x) for x in values]
        if len(v) != 12:
            raise ValueError(f"state takes 12 values, got {len(v)}")
        self.x = array("d", v)

    @property
    def rotor_speeds(self) -> list[float]:
        """``ω_1..ω_n``, rad/s (a new list)."""
        return _floats(self._w, self._n)

    @property
    def motor_cmd(self) -> list[float]:
        """The last step's commands as applied (clipped; NaN and failed motors read 0)."""
        return _floats(self._u, self._n)

    # --- outputs at the current state and inputs --------------------------------

    def thrust_torques(self) -> tuple[float, Vec3, float]:
        """``T``, ``(τφ, τθ, τψ)`` and ``Ω_r`` from the actual rotor speeds."""
        t, tp, tt, ts, om = self._wrench.of_speeds(self._w)
        return t, (tp, tt, ts), om

    @cython.cfunc
    def _acc6(self) -> tuple[cython.double, cython.double, cython.double, cython.double,
                             cython.double, cython.double]:
        if self.on_ground:  # the ground's reaction balances every force (see _contact)
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        return self._free_acc6()

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _free_acc6(self) -> tuple[cython.double, cython.double, cython.double,
                                  cython.double, cython.double, cython.double]:
        s: cython.double[::1] = self.x
        self._c.hold(self.disturbance)
        return self._c.acc(s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11],
                           self._wrench.of_speeds(self._w))

    def accel(self) -> Vec3:
        """World linear acceleration ``(ẍ, ÿ, z̈)`` of eq. (49), m/s²."""
        a: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                 cython.double] = self._acc6()
        return a[0], a[1], a[2]

    def euler_acc(self) -> Vec3:
        """``(φ̈, θ̈, ψ̈)`` of eq. (49), rad/s²."""
        a: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                 cython.double] = self._acc6()
        return a[3], a[4], a[5]

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def specific_force_body(self) -> tuple[cython.double, cython.double, cython.double]:
        """Ideal accelerometer, body FLU: ``Rᵀ (a + (0, 0, g))``; (0, 0, +g) at hover."""
        a: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                 cython.double] = self._acc6()  # accel(), one call less (every control step)
        ax: cython.double = a[0]
        ay: cython.double = a[1]
        az: cython.double = a[2] + self._c.g
        s: cython.double[::1] = self.x
        phi: cython.double = s[6]
        theta: cython.double = s[7]
        psi: cython.double = s[8]
        cf: cython.double = cos(phi)
        sf: cython.double = sin(phi)
        ct: cython.double = cos(theta)
        st: cython.double = sin(theta)
        cs: cython.double = cos(psi)
        ss: cython.double = sin(psi)
        # Rᵀ a with R = Rz(ψ) Ry(θ) Rx(φ) (columns of R as rows), same as frames.world_to_body.
        return (
            ct * cs * ax + ct * ss * ay - st * az,
            (sf * st * cs - cf * ss) * ax + (sf * st * ss + cf * cs) * ay + sf * ct * az,
            (cf * st * cs + sf * ss) * ax + (cf * st * ss - sf * cs) * ay + cf * ct * az,
        )

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def finite(self) -> cython.bint:
        """Every state value and rotor speed finite: false once the integration has
        overflowed (or a NaN came out of it), after which no sensor can be modelled."""
        s: cython.double[::1] = self.x
        w: cython.double[::1] = self._w
        i: cython.Py_ssize_t
        for i in range(12):
            if not isfinite(s[i]):
                return False
        for i in range(self._n):
            if not isfinite(w[i]):
                return False
        return True

    @cython.ccall
    def body_rates(self) -> tuple:
        """Body FLU rates ``(p, q, r)`` from the Euler rates (ZYX kinematics)."""
        s: cython.double[::1] = self.x
        return euler_rates_to_body_rates(s[6], s[7], (s[9], s[10], s[11]))

    # --- convenience ------------------------------------------------------------

    @property
    def pos(self) -> Vec3:
        s: cython.double[::1] = self.x
        return s[0], s[1], s[2]

    @property
    def vel(self) -> Vec3:
        s: cython.double[::1] = self.x
        return s[3], s[4], s[5]

    @property
    def euler(self) -> Vec3:
        s: cython.double[::1] = self.x
        return s[6], s[7], s[8]

    @property
    def euler_rate(self) -> Vec3:
        s: cython.double[::1] = self.x
        return s[9], s[10], s[11]


@cython.final
@cython.cclass
class Eq49:
    """The coefficients of eq. (49) for one vehicle, and the ``D`` held over a step."""

    ax: cython.double  # (J_yy - J_zz)/J_xx
    ay: cython.double
    az: cython.double
    gx: cython.double  # I_r/J_xx
    gy: cython.double
    kf: cython.double  # ϑ_φ/J_xx
    kt: cython.double
    ks: cython.double
    ijx: cython.double  # 1/J_xx
    ijy: cython.double
    ijz: cython.double
    kx: cython.double  # ϑ_x/m
    ky: cython.double
    kz: cython.double
    im: cython.double  # 1/m
    g: cython.double
    use_abs: cython.bint  # rotational drag φ̇|φ̇| (else φ̇², as printed)
    d0: cython.double  # D_x..D_ψ of the current step
    d1: cython.double
    d2: cython.double
    d3: cython.double
    d4: cython.double
    d5: cython.double

    def __init__(self, p: VehicleParams) -> None:
        self.ax, self.ay, self.az = ((p.Jyy - p.Jzz) / p.Jxx, (p.Jzz - p.Jxx) / p.Jyy,
                                     (p.Jxx - p.Jyy) / p.Jzz)
        self.gx, self.gy = p.Irr / p.Jxx, p.Irr / p.Jyy
        self.kf, self.kt, self.ks = (p.drag_rot[0] / p.Jxx, p.drag_rot[1] / p.Jyy,
                                     p.drag_rot[2] / p.Jzz)
        self.ijx, self.ijy, self.ijz = 1.0 / p.Jxx, 1.0 / p.Jyy, 1.0 / p.Jzz
        self.kx, self.ky, self.kz = (p.drag_xyz[0] / p.mass, p.drag_xyz[1] / p.mass,
                                     p.drag_xyz[2] / p.mass)
        self.im, self.g = 1.0 / p.mass, p.g
        self.use_abs = p.drag_rot_form == "abs"
        self.hold(_ZERO6)

    @cython.ccall
    def hold(self, d: tuple) -> None:
        """``D_x..D_ψ`` for the coming step (held over it, as eq. 49 adds them)."""
        self.d0, self.d1, self.d2, self.d3, self.d4, self.d5 = d

    @cython.ccall
    def acc(self, vx: cython.double, vy: cython.double, vz: cython.double,
            phi: cython.double, th: cython.double, psi: cython.double,
            dphi: cython.double, dth: cython.double, dpsi: cython.double,
            u: tuple[cython.double, cython.double, cython.double, cython.double,
                     cython.double]) -> tuple[cython.double, cython.double, cython.double,
                                              cython.double, cython.double, cython.double]:
        """Eq. (49): ``(ẍ, ÿ, z̈, φ̈, θ̈, ψ̈)`` for wrench ``u = (T, τφ, τθ, τψ, Ω_r)``."""
        cf: cython.double = cos(phi)
        sf: cython.double = sin(phi)
        ct: cython.double = cos(th)
        st: cython.double = sin(th)
        cs: cython.double = cos(psi)
        ss: cython.double = sin(psi)
        tm: cython.double = u[0] * self.im
        rf: cython.double = dphi
        rt: cython.double = dth
        rs: cython.double = dpsi
        if self.use_abs:
            rf, rt, rs = fabs(dphi), fabs(dth), fabs(dpsi)
        om: cython.double = u[4]
        return (
            -self.kx * vx + (cf * st * cs + sf * ss) * tm + self.d0,
            -self.ky * vy + (cf * st * ss - sf * cs) * tm + self.d1,
            -self.kz * vz - self.g + cf * ct * tm + self.d2,
            dth * dpsi * self.ax - self.gx * om * dth - self.kf * dphi * rf + self.ijx * u[1]
            + self.d3,
            dphi * dpsi * self.ay + self.gy * om * dphi - self.kt * dth * rt + self.ijy * u[2]
            + self.d4,
            dphi * dth * self.az - self.ks * dpsi * rs + self.ijz * u[3] + self.d5,
        )

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def rk4(self, s: cython.double[::1], h: cython.double,
            u0: tuple[cython.double, cython.double, cython.double, cython.double,
                      cython.double],
            uh: tuple[cython.double, cython.double, cython.double, cython.double,
                      cython.double],
            ue: tuple[cython.double, cython.double, cython.double, cython.double,
                      cython.double]) -> None:
        """One classical RK4 step of eq. (49) of the state ``s`` (in place) with ``D`` held.

        The wrench is known at the stage times: ``u0`` at t0, ``uh`` at t0 + h/2
        (stages 2 and 3), ``ue`` at t0 + h. Stage k evaluates eq. (49) at
        ``v + h_k a_(k-1)``, ``η + h_k η̇_(k-1)``, ``η̇ + h_k η̈_(k-1)``.
        """
        x: cython.double = s[0]
        y: cython.double = s[1]
        z: cython.double = s[2]
        v0: cython.double = s[3]
        v1: cython.double = s[4]
        v2: cython.double = s[5]
        e0: cython.double = s[6]
        e1: cython.double = s[7]
        e2: cython.double = s[8]
        r0: cython.double = s[9]
        r1: cython.double = s[10]
        r2: cython.double = s[11]
        h2: cython.double = 0.5 * h
        # the stages' accelerations as C doubles (an untyped local would box them)
        a1: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                  cython.double]
        a2: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                  cython.double]
        a3: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                  cython.double]
        a4: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                  cython.double]
        a1 = self.acc(v0, v1, v2, e0, e1, e2, r0, r1, r2, u0)
        v20: cython.double = v0 + h2 * a1[0]
        v21: cython.double = v1 + h2 * a1[1]
        v22: cython.double = v2 + h2 * a1[2]
        r20: cython.double = r0 + h2 * a1[3]
        r21: cython.double = r1 + h2 * a1[4]
        r22: cython.double = r2 + h2 * a1[5]
        a2 = self.acc(v20, v21, v22, e0 + h2 * r0, e1 + h2 * r1, e2 + h2 * r2,
                      r20, r21, r22, uh)
        v30: cython.double = v0 + h2 * a2[0]
        v31: cython.double = v1 + h2 * a2[1]
        v32: cython.double = v2 + h2 * a2[2]
        r30: cython.double = r0 + h2 * a2[3]
        r31: cython.double = r1 + h2 * a2[4]
        r32: cython.double = r2 + h2 * a2[5]
        a3 = self.acc(v30, v31, v32, e0 + h2 * r20, e1 + h2 * r21, e2 + h2 * r22,
                      r30, r31, r32, uh)
        v40: cython.double = v0 + h * a3[0]
        v41: cython.double = v1 + h * a3[1]
        v42: cython.double = v2 + h * a3[2]
        r40: cython.double = r0 + h * a3[3]
        r41: cython.double = r1 + h * a3[4]
        r42: cython.double = r2 + h * a3[5]
        a4 = self.acc(v40, v41, v42, e0 + h * r30, e1 + h * r31, e2 + h * r32,
                      r40, r41, r42, ue)
        h6: cython.double = h / 6.0
        s[0] = x + h6 * (v0 + 2.0 * (v20 + v30) + v40)
        s[1] = y + h6 * (v1 + 2.0 * (v21 + v31) + v41)
        s[2] = z + h6 * (v2 + 2.0 * (v22 + v32) + v42)
        s[3] = v0 + h6 * (a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0])
        s[4] = v1 + h6 * (a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1])
        s[5] = v2 + h6 * (a1[2] + 2.0 * (a2[2] + a3[2]) + a4[2])
        s[6] = e0 + h6 * (r0 + 2.0 * (r20 + r30) + r40)
        s[7] = e1 + h6 * (r1 + 2.0 * (r21 + r31) + r41)
        s[8] = e2 + h6 * (r2 + 2.0 * (r22 + r32) + r42)
        s[9] = r0 + h6 * (a1[3] + 2.0 * (a2[3] + a3[3]) + a4[3])
        s[10] = r1 + h6 * (a1[4] + 2.0 * (a2[4] + a3[4]) + a4[4])
        s[11] = r2 + h6 * (a1[5] + 2.0 * (a2[5] + a3[5]) + a4[5])


@cython.cfunc
@cython.boundscheck(False)
@cython.wraparound(False)
def _floats(v: cython.double[::1], n: cython.Py_ssize_t) -> list:
    """The first ``n`` values of ``v`` as a new list of floats."""
    return [v[i] for i in range(n)]
