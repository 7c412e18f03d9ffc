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
from collections.abc import Callable, Sequence
from typing import Any

from mavshared.frames import euler_rates_to_body_rates
from sim.rotors import hover_speeds, lag_factor, make_wrench
from sim.vehicle import VehicleParams

Vec3 = tuple[float, float, float]
_ZERO6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
MAX_DT = 1e-3  # s: the 100 rad/s scenario disturbances need a step of 1 ms or less


class Quadrotor:
    """Rigid body of eq. (49) with rotors and motors; ``step`` advances it by ``dt``."""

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
        self.state: list[float] = [float(v) for v in (*pos, *vel, *euler, *euler_rate)]
        if len(self.state) != 12:
            raise ValueError("pos, vel, euler and euler_rate take 3 values each")
        n = len(p.rotors)
        speeds = hover_speeds(p) if rotor_speeds is None else [float(w) for w in rotor_speeds]
        if len(speeds) != n:
            raise ValueError(f"rotor_speeds takes {n} values, got {len(speeds)}")
        self.rotor_speeds: list[float] = [min(max(p.omega_min, w), p.omega_max) for w in speeds]
        span = p.omega_max - p.omega_min
        self.motor_cmd: list[float] = [(w - p.omega_min) / span for w in self.rotor_speeds]
        self.disturbance: tuple[float, ...] = _ZERO6
        # The world's changes (sim/disturbances.py DisturbanceSet.apply): the vehicle file's
        # values, the air's velocity (world NWU; its drag enters D), motor efficiencies.
        self.nominal = params
        self.wind: Vec3 = (0.0, 0.0, 0.0)
        self.efficiency: tuple[float, ...] = (1.0,) * len(params.rotors)
        self._dead: list[bool] | None = None  # failed motors (efficiency 0): command reads 0
        self.nan_commands = 0  # NaN motor commands seen (each read as 0, motor off)
        # Flat ground at world z = ground_z (None: eq. 49 free flight, the paper's model).
        self.ground_z: float | None = None
        self.on_ground = False
        self._wrench = make_wrench(p)
        self._span = span
        self._n = n
        self._dt = -1.0
        self._t_ref, self._k = 0.0, 0
        self._e_half = self._e_full = 0.0
        self._c = _constants(p)

    # --- integration ------------------------------------------------------------

    def step(self, dt: float, motor_cmd: Sequence[float], disturbance: Sequence[float]) -> None:
        """Advance by ``dt`` (≤ 1 ms) with motor commands in [0, 1] and ``D_x..D_ψ`` held."""
        if dt != self._dt:
            self._set_dt(dt)
        if len(motor_cmd) != self._n:
            raise ValueError(f"motor_cmd takes {self._n} values, got {len(motor_cmd)}")
        if self._dead is not None:
            motor_cmd = [0.0 if dead else u for u, dead in zip(motor_cmd, self._dead,
                                                                strict=True)]
        wmin, span = self.params.omega_min, self._span
        eh, ef = self._e_half, self._e_full
        cu, wc, wh, we = [], [], [], []
        for u, w in zip(motor_cmd, self.rotor_speeds):  # noqa: B905 (length checked)
            if not 0.0 <= u <= 1.0:  # rotors.clip_command, inlined; NaN reads as 0
                if u != u:
                    self.nan_commands += 1
                u = 1.0 if u > 1.0 else 0.0
            c = wmin + u * span
            cu.append(u)
            wc.append(c)
            wh.append(c + (w - c) * eh)
            we.append(c + (w - c) * ef)
        w0 = self.rotor_speeds
        wrench = self._wrench
        u0 = wrench(w0 if self.params.time_constant > 0.0 else wc)
        uh = wrench(wh)
        ue = wrench(we)
        dist = tuple(disturbance)
        if len(dist) != 6:
            raise ValueError(f"disturbance takes 6 values D_x..D_ψ, got {len(dist)}")
        self.state = _rk4(self.state, dt, u0, uh, ue, dist, self._c)
        self.rotor_speeds = we
        self.motor_cmd = cu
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
        s = self.state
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
        self._c = _constants(self.params)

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
        return c[11] * wind[0], c[12] * wind[1], c[13] * wind[2]

    @property
    def t(self) -> float:
        """Simulated time, s."""
        return self._t

    @t.setter
    def t(self, value: float) -> None:
        self._t = self._t_ref = float(value)
        self._k = 0

    # --- outputs at the current state and inputs --------------------------------

    def thrust_torques(self) -> tuple[float, Vec3, float]:
        """``T``, ``(τφ, τθ, τψ)`` and ``Ω_r`` from the actual rotor speeds."""
        t, tp, tt, ts, om = self._wrench(self.rotor_speeds)
        return t, (tp, tt, ts), om

    def _acc6(self) -> tuple[float, ...]:
        if self.on_ground:  # the ground's reaction balances every force (see _contact)
            return _ZERO6
        return self._free_acc6()

    def _free_acc6(self) -> tuple[float, ...]:
        s = self.state
        return _acc(s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11],
                    self._wrench(self.rotor_speeds), self.disturbance, self._c)

    def accel(self) -> Vec3:
        """World linear acceleration ``(ẍ, ÿ, z̈)`` of eq. (49), m/s²."""
        a = self._acc6()
        return a[0], a[1], a[2]

    def euler_acc(self) -> Vec3:
        """``(φ̈, θ̈, ψ̈)`` of eq. (49), rad/s²."""
        a = self._acc6()
        return a[3], a[4], a[5]

    def specific_force_body(self) -> Vec3:
        """Ideal accelerometer, body FLU: ``Rᵀ (a + (0, 0, g))``; (0, 0, +g) at hover."""
        ax, ay, az = self._acc6()[:3]  # accel(), one call less (every control step)
        az += self.params.g
        phi, theta, psi = self.state[6], self.state[7], self.state[8]
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cs, ss = math.cos(psi), math.sin(psi)
        # Rᵀ a with R = Rz(ψ) Ry(θ) Rx(φ) (columns of R as rows), same as frames.world_to_body.
        return (
            ct * cs * ax + ct * ss * ay - st * az,
            (sf * st * cs - cf * ss) * ax + (sf * st * ss + cf * cs) * ay + sf * ct * az,
            (cf * st * cs + sf * ss) * ax + (cf * st * ss - sf * cs) * ay + cf * ct * az,
        )

    def body_rates(self) -> Vec3:
        """Body FLU rates ``(p, q, r)`` from the Euler rates (ZYX kinematics)."""
        s = self.state
        return euler_rates_to_body_rates(s[6], s[7], (s[9], s[10], s[11]))

    # --- convenience ------------------------------------------------------------

    @property
    def pos(self) -> Vec3:
        s = self.state
        return s[0], s[1], s[2]

    @property
    def vel(self) -> Vec3:
        s = self.state
        return s[3], s[4], s[5]

    @property
    def euler(self) -> Vec3:
        s = self.state
        return s[6], s[7], s[8]

    @property
    def euler_rate(self) -> Vec3:
        s = self.state
        return s[9], s[10], s[11]


def _constants(p: VehicleParams) -> tuple[float, ...]:
    """Coefficients of eq. (49), computed once per vehicle."""
    return (
        (p.Jyy - p.Jzz) / p.Jxx, (p.Jzz - p.Jxx) / p.Jyy, (p.Jxx - p.Jyy) / p.Jzz,
        p.Irr / p.Jxx, p.Irr / p.Jyy,
        p.drag_rot[0] / p.Jxx, p.drag_rot[1] / p.Jyy, p.drag_rot[2] / p.Jzz,
        1.0 / p.Jxx, 1.0 / p.Jyy, 1.0 / p.Jzz,
        p.drag_xyz[0] / p.mass, p.drag_xyz[1] / p.mass, p.drag_xyz[2] / p.mass,
        1.0 / p.mass, p.g, 1.0 if p.drag_rot_form == "abs" else 0.0,
    )


# Eq. (49) for one set of stage values, written once: :func:`_acc` and the unrolled
# :func:`_rk4` are generated from it (one RK4 step is four of these; a call per
# stage, with its 12 arguments and result tuple, cost a quarter of the step:
# 6.7 -> 5.1 µs, bench/bench_model.py).
# ``{o}`` names the outputs; the other fields name the stage's inputs.
_EQ49 = """\
    cf, sf = cos({phi}), sin({phi})
    ct, st = cos({th}), sin({th})
    cs, ss = cos({psi}), sin({psi})
    tm = {thrust} * im
    if use_abs:
        rf, rt, rs = abs({dphi}), abs({dth}), abs({dpsi})
    else:
        rf, rt, rs = {dphi}, {dth}, {dpsi}
    {o}0 = -kx * {vx} + (cf * st * cs + sf * ss) * tm + d0
    {o}1 = -ky * {vy} + (cf * st * ss - sf * cs) * tm + d1
    {o}2 = -kz * {vz} - g + cf * ct * tm + d2
    {o}3 = {dth} * {dpsi} * ax - gx * {om} * {dth} - kf * {dphi} * rf + ijx * {tphi} + d3
    {o}4 = {dphi} * {dpsi} * ay + gy * {om} * {dphi} - kt * {dth} * rt + ijy * {tth} + d4
    {o}5 = {dphi} * {dth} * az - ks * {dpsi} * rs + ijz * {tpsi} + d5
"""
_PROLOGUE = """\
    (ax, ay, az, gx, gy, kf, kt, ks, ijx, ijy, ijz, kx, ky, kz, im, g, use_abs) = c
    d0, d1, d2, d3, d4, d5 = d
"""


def _eq49(o: str, vel: str, ang: str, rate: str, wrench: str) -> str:
    """:data:`_EQ49` for outputs ``o0..o5`` from stage variables ``vel0..2`` etc."""
    return _EQ49.format(
        o=o, vx=f"{vel}0", vy=f"{vel}1", vz=f"{vel}2", phi=f"{ang}0", th=f"{ang}1",
        psi=f"{ang}2", dphi=f"{rate}0", dth=f"{rate}1", dpsi=f"{rate}2", thrust=f"{wrench}t",
        tphi=f"{wrench}p", tth=f"{wrench}q", tpsi=f"{wrench}r", om=f"{wrench}o")


def _gen_acc_src() -> str:
    return (
        "def _acc(vx0, vx1, vx2, an0, an1, an2, ra0, ra1, ra2, u, d, c):\n"
        + _PROLOGUE
        + "    wt, wp, wq, wr, wo = u\n"
        + _eq49("a", "vx", "an", "ra", "w")
        + "    return a0, a1, a2, a3, a4, a5\n"
    )


def _gen_rk4_src() -> str:
    """Classical RK4, stages unrolled; stage k's inputs are ``v{k}``, ``e{k}`` (angles), ``r{k}``.

    Same operations in the same order as four :func:`_acc` calls on
    ``v2 = v + h/2 a1``, ``η2 = η + h/2 η̇``, ... (bit-identical).
    """
    lines = [
        "def _rk4(s, h, u0, uh, ue, d, c):",
        "    x, y, z, v10, v11, v12, e10, e11, e12, r10, r11, r12 = s",
        _PROLOGUE.rstrip("\n"),
        "    u0t, u0p, u0q, u0r, u0o = u0",
        "    uht, uhp, uhq, uhr, uho = uh",
        "    uet, uep, ueq, uer, ueo = ue",
        "    h2 = 0.5 * h",
    ]
    wrench = {1: "u0", 2: "uh", 3: "uh", 4: "ue"}
    step = {2: "h2", 3: "h2", 4: "h"}
    for k in range(1, 5):
        if k > 1:
            hk, j = step[k], k - 1
            for i in range(3):  # v_k = v + h_k a_(k-1), η_k = η + h_k η̇_(k-1), η̇_k = η̇ + ...
                lines.append(f"    v{k}{i} = v1{i} + {hk} * a{j}{i}")
            for i in range(3):
                lines.append(f"    r{k}{i} = r1{i} + {hk} * a{j}{i + 3}")
            for i in range(3):
                lines.append(f"    e{k}{i} = e1{i} + {hk} * r{j}{i}")
        body = _eq49(f"a{k}", f"v{k}", f"e{k}", f"r{k}", wrench[k])
        lines.append(body.rstrip("\n"))
    lines.append("    h6 = h / 6.0")
    out = []
    for name, i in (("x", 0), ("y", 1), ("z", 2)):  # positions: stage velocities
        out.append(f"{name} + h6 * (v1{i} + 2.0 * (v2{i} + v3{i}) + v4{i})")
    for i in range(3):
        out.append(f"v1{i} + h6 * (a1{i} + 2.0 * (a2{i} + a3{i}) + a4{i})")
    for i in range(3):  # angles: stage rates
        out.append(f"e1{i} + h6 * (r1{i} + 2.0 * (r2{i} + r3{i}) + r4{i})")
    for i in range(3):
        out.append(f"r1{i} + h6 * (a1{i + 3} + 2.0 * (a2{i + 3} + a3{i + 3}) + a4{i + 3})")
    lines.append("    return [" + ", ".join(out) + "]")
    return "\n".join(lines) + "\n"


def _compile(src: str, name: str) -> Callable[..., Any]:
    namespace: dict[str, Any] = {"cos": math.cos, "sin": math.sin}
    exec(compile(src, f"<sim.model {name}>", "exec"), namespace)
    return namespace[name]


_acc = _compile(_gen_acc_src(), "_acc")
_acc.__doc__ = """Eq. (49): ``(ẍ, ÿ, z̈, φ̈, θ̈, ψ̈)`` at ``(vx, vy, vz, φ, θ, ψ, φ̇, θ̇, ψ̇)``
for wrench ``u = (T, τφ, τθ, τψ, Ω_r)``, ``D`` = ``d``, constants ``c`` (:func:`_constants`)."""
_rk4 = _compile(_gen_rk4_src(), "_rk4")
_rk4.__doc__ = """``_rk4(s, h, u0, uh, ue, d, c)``: one classical RK4 step of eq. (49) from state
``s``, wrench at t0, t0 + h/2 (stages 2, 3) and t0 + h, ``D`` held; a new state list."""
