"""Pieces shared by the sliding-mode controllers (FORITSM, Feng 2014) and the PID.

* :func:`sig` — ``sig(x)^μ = sign(x)|x|^μ`` with a linear core, because the
  slope of ``|x|^μ`` (μ < 1) is infinite at 0 and a sampled loop chatters there.
* :func:`model_drift` — the known part of eq. (49) per channel (drag with the
  sign that cancels the model's, NOTES 2; Coriolis and gyroscopic terms).
* :func:`thrust_attitude` — eqs. (50)-(52) inverted, with tilt and thrust limits.
* :class:`CommandFilter` — second-order filter giving ``φ_d, θ_d`` and their
  first two derivatives to the inner loop (NOTES 3).
* :class:`CascadedSlidingMode` — the common outer/inner structure of eqs.
  (57)-(84): surfaces, ``U = U0 + U1`` per channel, saturation and anti-windup;
  subclasses supply the integral term ``Λ D^(β-1) S_I`` and the switching part U1.

Channels are ordered ``x, y, z, φ, θ, ψ`` everywhere (:data:`AXES`). Plain floats:
the per-channel arithmetic is tiny, numpy is used only for the fractional banks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

from fomav.control.airframe import Airframe
from fomav.control.base import Command, Reference, VehicleState
from mavshared.frames import wrap_pi

AXES: tuple[str, ...] = ("x", "y", "z", "phi", "theta", "psi")


# --- sig() and the Lemma 1 exponents -------------------------------------------

def sig(x: float, mu: float, eps: float) -> float:
    """``sign(x)|x|^μ``, replaced by the chord ``x·eps^(μ-1)`` inside ``|x| < eps``.

    The core keeps the function continuous (both sides give ``eps^μ`` at
    ``|x| = eps``) and bounds its slope by ``eps^(μ-1)``: the local linear gain
    a sampled loop sees. ``eps = 0`` gives the paper's function.
    """
    ax = abs(x)
    if ax >= eps:
        return math.copysign(ax**mu, x)
    return x * eps ** (mu - 1.0)


def lemma1_mu1(mu2: float) -> float:
    """Lemma 1 / eq. (10) for n = 2: ``μ1 = μ2/(2-μ2)`` (μ1 on e, μ2 on ė; NOTES 4)."""
    return mu2 / (2.0 - mu2)


def sign(x: float) -> float:
    """``sign(x)`` in {-1, 0, 1} as a float."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


# --- the known dynamics of eq. (49) --------------------------------------------

def model_drift(
    af: Airframe, vel: Sequence[float], rates: Sequence[float], omega_r: float
) -> tuple[float, float, float, float, float, float]:
    """The torque- and thrust-free part of eq. (49) in each channel's own variable.

    Translation: ``-ϑ/m v`` (gravity is inside the virtual input ``P_z``, eq. 52);
    attitude: Coriolis, gyroscopic ``Ω_r`` and drag terms divided by ``J``.
    The controllers subtract this (U0 = -F ..., eqs. 68/71/74/77/80/83) with the
    sign that cancels the model's (NOTES 2).
    """
    c = _DRIFT_CONSTANTS.get(id(af))
    if c is None or c[0] is not af:  # the airframe is frozen: its constants never change
        c = _DRIFT_CONSTANTS[id(af)] = (af, drift_constants(af))
    return drift_terms(c[1], vel, rates, omega_r)


_DRIFT_CONSTANTS: dict[int, tuple[Airframe, tuple[float, ...]]] = {}


def drift_constants(af: Airframe) -> tuple[float, ...]:
    """The airframe constants of :func:`model_drift`, computed once per airframe."""
    m = af.mass
    jx, jy, jz = af.Jxx, af.Jyy, af.Jzz
    return (-af.drag_xyz[0] / m, -af.drag_xyz[1] / m, -af.drag_xyz[2] / m,
            jx, jy, jz, jy - jz, jz - jx, jx - jy, af.Irr / jx, af.Irr / jy,
            af.drag_rot[0], af.drag_rot[1], af.drag_rot[2],
            1.0 if af.drag_rot_form == "abs" else 0.0)


def drift_terms(
    c: tuple[float, ...], vel: Sequence[float], rates: Sequence[float], omega_r: float
) -> tuple[float, float, float, float, float, float]:
    """:func:`model_drift` on :func:`drift_constants` (the per-step path; same arithmetic)."""
    kx, ky, kz, jx, jy, jz, cyz, czx, cxy, gx, gy, cp, ct, cs, use_abs = c
    dp, dt_, ds = rates
    if use_abs:  # rotational drag ϑ η̇|η̇| (dissipative), else ϑ η̇² as printed
        rp, rt, rs = cp * dp * abs(dp), ct * dt_ * abs(dt_), cs * ds * abs(ds)
    else:
        rp, rt, rs = cp * dp * dp, ct * dt_ * dt_, cs * ds * ds
    return (
        kx * vel[0],
        ky * vel[1],
        kz * vel[2],
        dt_ * ds * cyz / jx - gx * omega_r * dt_ - rp / jx,
        dp * ds * czx / jy + gy * omega_r * dp - rt / jy,
        dp * dt_ * cxy / jz - rs / jz,
    )


# --- eqs. (50)-(52) inverted ---------------------------------------------------

def thrust_attitude(
    px: float, py: float, pz: float, psi: float, mass: float, g: float,
    tilt_max: float, thrust_min: float, thrust_max: float,
) -> tuple[float, float, float, tuple[float, float, float]]:
    """Virtual inputs ``P`` -> ``(T, φ_d, θ_d, P_achieved)`` by inverting eqs. (50)-(52).

    ``a = (P_x, P_y, P_z + g) = R e3 T/m``, so ``T = m|a|``,
    ``φ_d = asin(m(P_x sinψ − P_y cosψ)/T)``, ``θ_d = atan2(P_x cosψ + P_y sinψ, P_z + g)``.
    Limits as PX4 applies them, vertical first: ``a_z`` at least ``thrust_min/m``,
    the horizontal part cut to the tilt cone, then the thrust capped at
    ``thrust_max`` by shortening the horizontal part. ``P_achieved`` is what
    the limited command asks for (anti-windup compares it with ``P``).
    """
    ax, ay, az = px, py, pz + g
    az = min(max(az, thrust_min / mass), thrust_max / mass)
    h = math.hypot(ax, ay)
    hmax = az * math.tan(tilt_max)
    amax = thrust_max / mass
    hmax = min(hmax, math.sqrt(max(amax * amax - az * az, 0.0)))
    if h > hmax:
        scale = hmax / h
        ax *= scale
        ay *= scale
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    thrust = mass * norm
    cs, ss = math.cos(psi), math.sin(psi)
    s = (ax * ss - ay * cs) / norm
    phi_d = math.asin(min(1.0, max(-1.0, s)))
    theta_d = math.atan2(ax * cs + ay * ss, az)
    return thrust, phi_d, theta_d, (ax, ay, az - g)


# --- command filter (NOTES 3) --------------------------------------------------

class CommandFilter:
    """Second-order filter ``ω²/(s² + 2ζω s + ω²)`` per channel, exact ZOH discretisation.

    Gives the inner loop ``φ_d, θ_d`` with their rates and accelerations, which
    the paper's laws need but never define. :meth:`output` is the state at
    ``t_k`` (inputs up to ``k-1``), so the inner loop can run on it before the
    outer loop has produced this step's raw command; :meth:`push` then feeds it.
    """

    def __init__(self, omega: float, zeta: float, dt: float, channels: int = 2) -> None:
        self.omega, self.zeta, self.dt, self.n = omega, zeta, dt, channels
        self._ad, self._bd = _zoh_second_order(omega, zeta, dt)
        self.reset()

    def reset(self, values: Sequence[float] | None = None) -> None:
        self.x = list(values) if values is not None else [0.0] * self.n
        self.v = [0.0] * self.n
        self.u = list(self.x)

    def output(self, i: int) -> tuple[float, float, float]:
        """``(y, ẏ, ÿ)`` of channel ``i``; ÿ uses the input held since the last push."""
        w = self.omega
        acc = w * w * (self.u[i] - self.x[i]) - 2.0 * self.zeta * w * self.v[i]
        return self.x[i], self.v[i], acc

    def push(self, values: Sequence[float]) -> None:
        """Advance one step with the raw commands ``values`` held over it."""
        (a11, a12, a21, a22), (b1, b2) = self._ad, self._bd
        for i, u in enumerate(values):
            x, v = self.x[i], self.v[i]
            self.x[i] = a11 * x + a12 * v + b1 * u
            self.v[i] = a21 * x + a22 * v + b2 * u
            self.u[i] = u


def _zoh_second_order(
    omega: float, zeta: float, dt: float
) -> tuple[tuple[float, float, float, float], tuple[float, float]]:
    """``exp(A dt)`` and ``∫exp(A s) ds B`` of ``ẍ = ω²(u − x) − 2ζω ẋ`` (computed once)."""
    import numpy as np

    m = np.zeros((3, 3))
    m[0, 1] = 1.0
    m[1, 0] = -omega * omega
    m[1, 1] = -2.0 * zeta * omega
    m[1, 2] = omega * omega
    e = expm_small(m * dt)
    f = [float(v) for v in e.ravel()]  # plain floats: numpy scalars are slow and leak types
    return (f[0], f[1], f[3], f[4]), (f[2], f[5])


def expm_small(a: Any) -> Any:
    """``exp(a)`` of a small matrix: scaling and squaring of an 18-term Taylor series.

    Enough for the 3x3 hold-equivalent above (tested against scipy.linalg.expm to
    1e-14); scipy.linalg would add 50 ms to the flight controller's start-up.
    """
    import numpy as np

    norm = float(np.abs(a).sum(axis=1).max())
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    a = a / 2.0**squarings
    term = result = np.eye(a.shape[0])
    for k in range(1, 19):
        term = term @ a / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


# --- saturation and limits shared by every controller --------------------------

# Gains-file ranges of the ``limits`` and ``command_filter`` sections (PID's limits too).
LIMIT_BOUNDS: dict[str, tuple[float, float]] = {
    "tilt_max": (0.05, 1.4),  # rad
    "thrust_min": (0.0, 0.5),  # fraction of the airframe's maximum thrust
    "thrust_max": (0.2, 1.0),
}
FILTER_BOUNDS: dict[str, tuple[float, float]] = {"omega": (1.0, 1e3), "zeta": (0.3, 3.0)}


def limit_values(gains: Mapping[str, Any], af: Airframe) -> tuple[float, float, float]:
    """``(tilt_max rad, thrust_min N, thrust_max N)`` from the ``limits`` gains section."""
    lim = gains["limits"]
    return (
        float(lim["tilt_max"]),
        float(lim["thrust_min"]) * af.thrust_max,
        float(lim["thrust_max"]) * af.thrust_max,
    )


def torque_limits(af: Airframe) -> tuple[float, float, float]:
    """Largest torque each axis can get alone from the rotor set (``ω ∈ [ω_min, ω_max]``)."""
    fmin, fmax = af.b * af.omega_min**2, af.b * af.omega_max**2
    arms = (
        [r.y for r in af.rotors],
        [-r.x for r in af.rotors],
        [-r.spin * af.d / af.b for r in af.rotors],
    )
    return tuple(  # type: ignore[return-value]
        sum(c * (fmax if c > 0 else fmin) for c in arm) for arm in arms
    )


def sat_dir(wanted: float, achieved: float, scale: float) -> int:
    """+1 if a limit cut ``wanted`` from above, -1 from below, else 0 (relative tolerance)."""
    tol = 1e-9 * (abs(wanted) + scale)
    if wanted - achieved > tol:
        return 1
    if achieved - wanted > tol:
        return -1
    return 0


class ActuatorFeedback:
    """Receives the mixer's report from the stack (see :class:`fomav.control.stack.ControlStack`).

    ``mixer_sat`` holds per ``(T, τφ, τθ, τψ)`` the sign of (wanted − achieved)
    of the last mixed command; controllers use it for anti-windup at the next step.
    """

    mixer_sat: list[int]

    def set_actuator_feedback(self, directions: Sequence[int]) -> None:
        self.mixer_sat = list(directions)


# --- the cascaded sliding-mode structure of eqs. (57)-(84) ---------------------

class CascadedSlidingMode(ActuatorFeedback):
    """Outer loop x, y, z -> ``P`` -> ``T, φ_d, θ_d``; inner loop φ, θ, ψ -> torques.

    Per channel (eqs. 57-62, 63-64, 67-84, NOTES 1-4), with ``e`` the tracking
    error (eqs. 53-56) and ``F`` the known drift of ``ë`` (:func:`model_drift`
    minus the reference acceleration)::

        S  = ë + κ2 sig(ė)^μ2 + κ1 sig(e)^μ1                  (57)-(62)
        σ  = S + I,   I = Λ D^(β-1) S_I  (subclass; 0 for Feng)  (16), (63)-(64)
        U0 = -F - κ2 sig(ė)^μ2 - κ1 sig(e)^μ1 - I              (21) with D^(β-1)
        U1 = switching(σ)  (subclass)                           (13) / (22)
        U  = U0 + U1                                            (20), (67)...

    so that ``σ = U1 + D`` (eqs. 24, 85-86) where the actuators follow. Outer
    ``U`` are ``P_x, P_y, P_z`` (eq. 52 form, gravity added in
    :func:`thrust_attitude`); inner ``U`` are angular accelerations and
    ``τ = J U`` (eqs. 76, 79, 82). ``ë`` is measured: ``state.acc − ref.acc`` and
    ``state.euler_acc − (φ̈_d, θ̈_d, ψ̈_d)``.

    Anti-windup: each channel carries the direction in which its command was
    cut at the last step (own tilt/thrust/torque limits, or the mixer's
    report); the subclass then feeds zero instead of an input that would push
    further that way (conditional integration).
    """

    name: ClassVar[str] = "sliding"
    # Offboard attitude (φ_d, θ_d, T) replacing the outer loop's output; ψ_d stays ref.yaw.
    # Set through ControlStack.set_attitude_target (fomav.commander's SET_ATTITUDE_TARGET).
    attitude_target: tuple[float, float, float] | None = None
    # The gains file (subclasses): per-axis key -> (lo, hi), and the keys an optimiser moves.
    AXIS_BOUNDS: ClassVar[Mapping[str, tuple[float, float]]] = {}
    TUNED: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def schema(cls) -> dict[str, Any]:
        """Schema of the gains file: limits, command filter, per-axis gains."""
        return {"limits": dict(LIMIT_BOUNDS), "command_filter": dict(FILTER_BOUNDS),
                "axes": {a: dict(cls.AXIS_BOUNDS) for a in AXES}}

    @classmethod
    def tunable(cls) -> dict[str, tuple[float, float]]:
        """``"axes.<axis>.<key>" -> (lo, hi)`` for the optimiser, plus the command filter's ω."""
        bounds = cls.AXIS_BOUNDS
        out = {f"axes.{a}.{k}": bounds[k] for a in AXES for k in cls.TUNED if k in bounds}
        out["command_filter.omega"] = (5.0, 100.0)  # trades attitude ISE against torque IADU
        return out

    def __init__(self, airframe: Airframe, gains: Mapping[str, Any], dt: float) -> None:
        self.af, self.gains, self.dt = airframe, gains, dt
        ax = [gains["axes"][a] for a in AXES]
        self.k1 = [float(g["kappa1"]) for g in ax]
        self.k2 = [float(g["kappa2"]) for g in ax]
        self.mu2 = [float(g["mu"]) for g in ax]
        self.mu1 = [lemma1_mu1(m) for m in self.mu2]
        self.eps = [float(g["sig_eps"]) for g in ax]
        self._par = [  # per channel: κ1, κ2, μ1, μ2, eps and the two core slopes of sig()
            (self.k1[i], self.k2[i], self.mu1[i], self.mu2[i], self.eps[i],
             self.eps[i] ** (self.mu1[i] - 1.0) if self.eps[i] > 0 else 0.0,
             self.eps[i] ** (self.mu2[i] - 1.0) if self.eps[i] > 0 else 0.0)
            for i in range(6)
        ]
        self.tilt_max, self.thrust_min, self.thrust_max = limit_values(gains, airframe)
        self.tau_max = torque_limits(airframe)
        cf = gains["command_filter"]
        self.cmd_filter = CommandFilter(float(cf["omega"]), float(cf["zeta"]), dt, 2)
        self.J = (airframe.Jxx, airframe.Jyy, airframe.Jzz)
        self.reset()

    # subclass hooks ----------------------------------------------------------
    def _reset_operators(self) -> None:
        """Forget the memories of the integral term and switching part."""

    def _integral(self, s: list[float], sat: list[int]) -> list[float]:
        """``Λ D^(β-1) S_I`` per channel at this step (inputs ``S``)."""
        return [0.0] * 6

    def _switching(self, sigma: list[float], sat: list[int]) -> list[float]:
        """``U1`` per channel at this step (inputs ``σ``)."""
        raise NotImplementedError

    # -------------------------------------------------------------------------
    def reset(self) -> None:
        self._k = 0
        self.sat = [0] * 6
        self.mixer_sat = [0, 0, 0, 0]
        self.cmd_filter.reset()
        self._reset_operators()

    def _sat_directions(self) -> list[int]:
        """Own-limit directions of the last step merged with the mixer's report."""
        ms = self.mixer_sat
        own = self.sat
        return [own[0], own[1], own[2] or ms[0], own[3] or ms[1], own[4] or ms[2],
                own[5] or ms[3]]

    def update(self, state: VehicleState, ref: Reference) -> Command:
        """One step of eqs. (53)-(84) for all six channels."""
        cf = self.cmd_filter
        euler = state.euler
        if self._k == 0:  # start the command filter at the measured attitude: e_φ(0) = 0
            cf.reset(euler[:2])
        self._k += 1
        fphi, fthe = cf.output(0), cf.output(1)
        rp, rv, ra = ref.pos, ref.vel, ref.acc
        pos, vel, rates, acc, eacc = (state.pos, state.vel, state.euler_rate, state.acc,
                                      state.euler_acc)
        e = [pos[0] - rp[0], pos[1] - rp[1], pos[2] - rp[2],  # (53)-(56)
             euler[0] - fphi[0], euler[1] - fthe[0], wrap_pi(euler[2] - ref.yaw)]
        de = [vel[0] - rv[0], vel[1] - rv[1], vel[2] - rv[2],
              rates[0] - fphi[1], rates[1] - fthe[1], rates[2] - ref.yaw_rate]
        ddr = (ra[0], ra[1], ra[2], fphi[2], fthe[2], ref.yaw_acc)
        dde = (acc[0] - ra[0], acc[1] - ra[1], acc[2] - ra[2],
               eacc[0] - fphi[2], eacc[1] - fthe[2], eacc[2] - ref.yaw_acc)
        drift = model_drift(self.af, vel, rates, state.omega_r)

        nom: list[float] = []
        s: list[float] = []
        for (k1, k2, mu1, mu2, eps, sl1, sl2), ei, dei, ddei in zip(  # noqa: B905 (all 6)
                self._par, e, de, dde):
            # κ2 sig(ė)^μ2 + κ1 sig(e)^μ1, sig() inlined (see sig()) for speed
            a = abs(dei)
            n2 = a**mu2 if a >= eps else a * sl2
            a = abs(ei)
            n1 = a**mu1 if a >= eps else a * sl1
            ni = (k2 * n2 if dei >= 0.0 else -k2 * n2) + (k1 * n1 if ei >= 0.0 else -k1 * n1)
            nom.append(ni)
            s.append(ddei + ni)  # (57)-(62)
        sat = self._sat_directions()
        integ = self._integral(s, sat)
        sigma = [s[0] + integ[0], s[1] + integ[1], s[2] + integ[2],  # (16), (63)-(64)
                 s[3] + integ[3], s[4] + integ[4], s[5] + integ[5]]
        u1 = self._switching(sigma, sat)  # (22) / (13)
        u0 = [ddr[0] - drift[0] - nom[0] - integ[0], ddr[1] - drift[1] - nom[1] - integ[1],
              ddr[2] - drift[2] - nom[2] - integ[2], ddr[3] - drift[3] - nom[3] - integ[3],
              ddr[4] - drift[4] - nom[4] - integ[4], ddr[5] - drift[5] - nom[5] - integ[5]]
        u = [u0[0] + u1[0], u0[1] + u1[1], u0[2] + u1[2],  # (21), NOTES 1-3
             u0[3] + u1[3], u0[4] + u1[4], u0[5] + u1[5]]

        g = self.af.g
        thrust, phi_d, theta_d, p_ach = thrust_attitude(
            u[0], u[1], u[2], euler[2], self.af.mass, g,
            self.tilt_max, self.thrust_min, self.thrust_max,
        )
        if self.attitude_target is not None:
            phi_d, theta_d, thrust = self.attitude_target
        cf.push((phi_d, theta_d))
        (jx, jy, jz), (lx, ly, lz) = self.J, self.tau_max
        wx, wy, wz = jx * u[3], jy * u[4], jz * u[5]  # τ = J U (76, 79, 82), then the limits
        tx, ty, tz = min(max(wx, -lx), lx), min(max(wy, -ly), ly), min(max(wz, -lz), lz)
        own = self.sat = [sat_dir(u[0], p_ach[0], g), sat_dir(u[1], p_ach[1], g),
                          sat_dir(u[2], p_ach[2], g), sat_dir(wx, tx, lx), sat_dir(wy, ty, ly),
                          sat_dir(wz, tz, lz)]
        internals = self._internals(e, de, s, sigma, u0, u1, u, sat)
        internals["sat_thrust"] = float(self.mixer_sat[0] != 0 or own[2] != 0)
        return Command(thrust, (tx, ty, tz), (phi_d, theta_d, ref.yaw), internals)

    def _internals(self, e, de, s, sigma, u0, u1, u, sat) -> dict[str, float]:
        """Stable names ``e_x ... sat_psi`` for the log (sat as -1/0/+1 floats)."""
        return _internals_dict(e, de, s, sigma, u0, u1, u, sat)


def _gen_internals_dict(extra: tuple[tuple[str, str], ...] = ()) -> Any:
    """``(e, de, S, σ, U0, U1, U, sat, *extra) -> {"e_x": e[0], ..., "sat_psi": float(sat[5])}``.

    Generated once as one dict display (constant keys): about twice as fast per
    step as ``dict(zip(keys, values))`` over the 48 values. ``extra`` adds
    ``(group, argument)`` pairs after ``sat`` (FORITSM's ``SI``), same key order
    as adding them one by one.
    """
    groups = ("e", "de", "S", "sigma", "U0", "U1", "U", "sat")
    args = ("e", "de", "s", "sigma", "u0", "u1", "u", "sat")
    groups += tuple(g for g, _ in extra)
    args += tuple(a for _, a in extra)
    items = []
    for g, a in zip(groups, args, strict=True):
        for i, axis in enumerate(AXES):
            value = f"float({a}[{i}])" if g == "sat" else f"{a}[{i}]"
            items.append(f"{(g + '_' + axis)!r}: {value}")
    src = f"def internals({', '.join(args)}):\n    return {{{', '.join(items)}}}\n"
    namespace: dict[str, Any] = {}
    exec(compile(src, "<sliding internals>", "exec"), namespace)
    return namespace["internals"]


_internals_dict = _gen_internals_dict()
