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

Channels are ordered ``x, y, z, φ, θ, ψ`` everywhere (:data:`AXES`). Plain floats
(C doubles where compiled: this module is part of the per-step core,
mavshared.compiled): the per-channel arithmetic is tiny, numpy is used only for
the fractional banks.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Mapping, Sequence
from math import hypot as _hypot  # a module global: no attribute lookup on math per call
from typing import Any, ClassVar

import cython
from cython.cimports.libc.math import asin, atan2, copysign, cos, fabs, sin, sqrt, tan

from fomav.control.airframe import Airframe
from fomav.control.base import Command, Reference, VehicleState

if cython.compiled:  # C-level calls (mavshared/frames.pxd, fields.pxd); the interpreter
    # imports the same
    from cython.cimports.fomav.control.fields import Fields
    from cython.cimports.mavshared.frames import wrap_pi
else:
    from fomav.control.fields import Fields
    from mavshared.frames import wrap_pi

AXES: tuple[str, ...] = ("x", "y", "z", "phi", "theta", "psi")


# --- sig() and the Lemma 1 exponents -------------------------------------------

@cython.ccall
def sig(x: cython.double, mu: cython.double, eps: cython.double) -> cython.double:
    """``sign(x)|x|^μ``, replaced by the chord ``x·eps^(μ-1)`` inside ``|x| < eps``.

    The core keeps the function continuous (both sides give ``eps^μ`` at
    ``|x| = eps``) and bounds its slope by ``eps^(μ-1)``: the local linear gain
    a sampled loop sees. ``eps = 0`` gives the paper's function.
    """
    ax: cython.double = fabs(x)
    p: cython.double
    if ax >= eps:
        p = ax**mu
        return copysign(p, x)
    p = eps ** (mu - 1.0)
    return x * p


def lemma1_mu1(mu2: float) -> float:
    """Lemma 1 / eq. (10) for n = 2: ``μ1 = μ2/(2-μ2)`` (μ1 on e, μ2 on ė; NOTES 4)."""
    return mu2 / (2.0 - mu2)


@cython.ccall
def sign(x: cython.double) -> cython.double:
    """``sign(x)`` in {-1, 0, 1} as a float."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


# --- the known dynamics of eq. (49) --------------------------------------------

@cython.final
@cython.cclass
class DriftModel:
    """The torque- and thrust-free part of eq. (49) for one airframe (:func:`model_drift`).

    Its constants are computed once (the airframe is frozen); :meth:`terms` is
    the per-step evaluation.
    """

    kx: cython.double
    ky: cython.double
    kz: cython.double
    jx: cython.double
    jy: cython.double
    jz: cython.double
    cyz: cython.double
    czx: cython.double
    cxy: cython.double
    gx: cython.double
    gy: cython.double
    cp: cython.double
    ct: cython.double
    cs: cython.double
    use_abs: cython.bint

    def __init__(self, af: Airframe) -> None:
        m = af.mass
        jx, jy, jz = af.Jxx, af.Jyy, af.Jzz
        self.kx, self.ky, self.kz = (-af.drag_xyz[0] / m, -af.drag_xyz[1] / m,
                                     -af.drag_xyz[2] / m)
        self.jx, self.jy, self.jz = jx, jy, jz
        self.cyz, self.czx, self.cxy = jy - jz, jz - jx, jx - jy
        self.gx, self.gy = af.Irr / jx, af.Irr / jy
        self.cp, self.ct, self.cs = af.drag_rot
        self.use_abs = af.drag_rot_form == "abs"

    @cython.ccall
    def terms(self, vx: cython.double, vy: cython.double, vz: cython.double,
              dp: cython.double, dt_: cython.double, ds: cython.double,
              omega_r: cython.double) -> tuple[cython.double, cython.double, cython.double,
                                               cython.double, cython.double, cython.double]:
        """``F`` per channel at velocity ``v``, Euler rates ``(φ̇, θ̇, ψ̇)`` and ``Ω_r``."""
        rp: cython.double
        rt: cython.double
        rs: cython.double
        if self.use_abs:  # rotational drag ϑ η̇|η̇| (dissipative), else ϑ η̇² as printed
            rp, rt, rs = self.cp * dp * fabs(dp), self.ct * dt_ * fabs(dt_), self.cs * ds * fabs(ds)
        else:
            rp, rt, rs = self.cp * dp * dp, self.ct * dt_ * dt_, self.cs * ds * ds
        jx: cython.double = self.jx
        jy: cython.double = self.jy
        jz: cython.double = self.jz
        return (
            self.kx * vx,
            self.ky * vy,
            self.kz * vz,
            dt_ * ds * self.cyz / jx - self.gx * omega_r * dt_ - rp / jx,
            dp * ds * self.czx / jy + self.gy * omega_r * dp - rt / jy,
            dp * dt_ * self.cxy / jz - rs / jz,
        )


def model_drift(
    af: Airframe, vel: Sequence[float], rates: Sequence[float], omega_r: float
) -> tuple[float, float, float, float, float, float]:
    """The torque- and thrust-free part of eq. (49) in each channel's own variable.

    Translation: ``-ϑ/m v`` (gravity is inside the virtual input ``P_z``, eq. 52);
    attitude: Coriolis, gyroscopic ``Ω_r`` and drag terms divided by ``J``.
    The controllers subtract this (U0 = -F ..., eqs. 68/71/74/77/80/83) with the
    sign that cancels the model's (NOTES 2).
    """
    return drift_model(af).terms(vel[0], vel[1], vel[2], rates[0], rates[1], rates[2],
                                 omega_r)


def drift_model(af: Airframe) -> DriftModel:
    """The :class:`DriftModel` of ``af``, built once per airframe."""
    c = _DRIFT_MODELS.get(id(af))
    if c is None or c[0] is not af:  # the airframe is frozen: its constants never change
        c = _DRIFT_MODELS[id(af)] = (af, DriftModel(af))
    return c[1]


_DRIFT_MODELS: dict[int, tuple[Airframe, DriftModel]] = {}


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
    t, phi_d, theta_d, ax, ay, az = _thrust_attitude(px, py, pz, psi, mass, g, tilt_max,
                                                      thrust_min, thrust_max)
    return t, phi_d, theta_d, (ax, ay, az)


@cython.cfunc
def _thrust_attitude(
    px: cython.double, py: cython.double, pz: cython.double, psi: cython.double,
    mass: cython.double, g: cython.double, tilt_max: cython.double,
    thrust_min: cython.double, thrust_max: cython.double,
) -> tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
           cython.double]:
    """:func:`thrust_attitude` with ``P_achieved`` flat (the controllers' per-step form)."""
    ax: cython.double = px
    ay: cython.double = py
    az: cython.double = pz + g
    az = min(max(az, thrust_min / mass), thrust_max / mass)
    h: cython.double = _hypot(ax, ay)  # CPython's hypot (not libm's): the same bits
    hmax: cython.double = az * tan(tilt_max)
    amax: cython.double = thrust_max / mass
    hmax = min(hmax, sqrt(max(amax * amax - az * az, 0.0)))
    scale: cython.double
    if h > hmax:
        scale = hmax / h
        ax *= scale
        ay *= scale
    norm: cython.double = sqrt(ax * ax + ay * ay + az * az)
    thrust: cython.double = mass * norm
    cs: cython.double = cos(psi)
    ss: cython.double = sin(psi)
    s: cython.double = (ax * ss - ay * cs) / norm
    phi_d: cython.double = asin(min(1.0, max(-1.0, s)))
    theta_d: cython.double = atan2(ax * cs + ay * ss, az)
    return thrust, phi_d, theta_d, ax, ay, az - g


# --- command filter (NOTES 3) --------------------------------------------------

@cython.final
@cython.cclass
class CommandFilter:
    """Second-order filter ``ω²/(s² + 2ζω s + ω²)`` per channel, exact ZOH discretisation.

    Gives the inner loop ``φ_d, θ_d`` with their rates and accelerations, which
    the paper's laws need but never define. :meth:`output` is the state at
    ``t_k`` (inputs up to ``k-1``), so the inner loop can run on it before the
    outer loop has produced this step's raw command; :meth:`push` then feeds it.
    The state ``x, v, u`` (lists) may be set from outside (a retune carries it over).
    """

    omega: cython.double  # readonly (sliding.pxd)
    zeta: cython.double  # readonly (sliding.pxd)
    dt: cython.double  # readonly (sliding.pxd)
    n: cython.Py_ssize_t  # readonly (sliding.pxd)
    x: list  # public (sliding.pxd)
    v: list  # public (sliding.pxd)
    u: list  # public (sliding.pxd)
    _a11: cython.double
    _a12: cython.double
    _a21: cython.double
    _a22: cython.double
    _b1: cython.double
    _b2: cython.double

    def __init__(self, omega: float, zeta: float, dt: float, channels: int = 2) -> None:
        self.omega, self.zeta, self.dt, self.n = omega, zeta, dt, channels
        (self._a11, self._a12, self._a21, self._a22), (self._b1, self._b2) = \
            _zoh_second_order(omega, zeta, dt)
        self.reset()

    def reset(self, values: Sequence[float] | None = None) -> None:
        self.x = list(values) if values is not None else [0.0] * self.n
        self.v = [0.0] * self.n
        self.u = list(self.x)

    @cython.ccall
    def output(self, i: cython.Py_ssize_t) -> tuple[cython.double, cython.double,
                                                     cython.double]:
        """``(y, ẏ, ÿ)`` of channel ``i``; ÿ uses the input held since the last push."""
        w: cython.double = self.omega
        x: cython.double = self.x[i]
        v: cython.double = self.v[i]
        u: cython.double = self.u[i]
        acc: cython.double = w * w * (u - x) - 2.0 * self.zeta * w * v
        return x, v, acc

    @cython.ccall
    def push(self, values: Sequence[float]) -> None:
        """Advance one step with the raw commands ``values`` held over it."""
        i: cython.Py_ssize_t
        for i in range(len(values)):
            self._push_one(i, values[i])

    @cython.cfunc
    def _push_one(self, i: cython.Py_ssize_t, u: cython.double) -> cython.void:
        """Channel ``i`` of :meth:`push`."""
        x: cython.double = self.x[i]
        v: cython.double = self.v[i]
        self.x[i] = self._a11 * x + self._a12 * v + self._b1 * u
        self.v[i] = self._a21 * x + self._a22 * v + self._b2 * u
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


@cython.ccall
def sat_dir(wanted: cython.double, achieved: cython.double, scale: cython.double) -> cython.int:
    """+1 if a limit cut ``wanted`` from above, -1 from below, else 0 (relative tolerance)."""
    tol: cython.double = 1e-9 * (fabs(wanted) + scale)
    if wanted - achieved > tol:
        return 1
    if achieved - wanted > tol:
        return -1
    return 0


@cython.cfunc
def direction(x: object) -> cython.double:
    """A saturation direction (-1, 0, +1; an int or a float) as a double, an int without
    ``float()``'s call (the hooks' anti-windup tests ``v * d``: the same result)."""
    n: cython.long
    if type(x) is int:
        n = x
        return n
    return x


# --- the cascaded sliding-mode structure of eqs. (57)-(84) ---------------------

# the step's reads of its state and reference, and its command (fomav.control.fields)
_STATE = Fields("t", "pos", "vel", "acc", "euler", "euler_rate", "euler_acc", "omega_r")
_REF = Fields("pos", "vel", "acc", "yaw", "yaw_rate", "yaw_acc")
_COMMAND = Fields("thrust", "torque", "attitude_target", "internals")

# The internals' names, group by group and channel by channel: "e_x" ... "sat_psi" (the
# log's keys), in the order take_internals writes their values
_GROUPS = ("e", "de", "S", "sigma", "U0", "U1", "U", "sat")
_BASE_NAMES: tuple[str, ...] = tuple(f"{g}_{a}" for g in _GROUPS for a in AXES)


@cython.cclass
class CascadedSlidingMode:
    """Outer loop x, y, z -> ``P`` -> ``T, φ_d, θ_d``; inner loop φ, θ, ψ -> torques.

    Per channel (eqs. 57-62, 63-64, 67-84, NOTES 1-4), with ``e`` the tracking
    error (eqs. 53-56) and ``F`` the known drift of ``ë`` (:meth:`drift`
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

    A compiled class (the per-step core); subclasses are plain Python classes
    overriding the hooks below (:meth:`_integral`, :meth:`_switching`,
    :meth:`_reset_operators`, :meth:`_add_internals`, :meth:`drift`). It
    implements the optional part of :class:`fomav.control.base.ControllerBase`
    (attitude target, actuator feedback, schema, tunable).
    """

    name: ClassVar[str] = "sliding"
    # The gains file (subclasses): per-axis key -> (lo, hi), and the keys an optimiser moves.
    AXIS_BOUNDS: ClassVar[dict[str, Any]] = {}  # per key: (lo, hi)
    TUNED: ClassVar[tuple[str, ...]] = ()

    af: object  # public (sliding.pxd)
    gains: object  # public (sliding.pxd)
    dt: cython.double  # public (sliding.pxd)
    k1: list  # public (sliding.pxd)
    k2: list  # public (sliding.pxd)
    mu1: list  # public (sliding.pxd)
    mu2: list  # public (sliding.pxd)
    eps: list  # public (sliding.pxd)
    tilt_max: cython.double  # public (sliding.pxd)
    thrust_min: cython.double  # public (sliding.pxd)
    thrust_max: cython.double  # public (sliding.pxd)
    tau_max: tuple  # public (sliding.pxd)
    J: tuple  # public (sliding.pxd)
    cmd_filter: CommandFilter  # public (sliding.pxd)
    # Offboard attitude (φ_d, θ_d, T) replacing the outer loop's output; ψ_d stays ref.yaw.
    # Set through ControlStack.set_attitude_target (fomav.commander's SET_ATTITUDE_TARGET).
    attitude_target: object  # public (sliding.pxd)
    # memories carried over by a retune (fomav.params.live): steps, own and mixer saturation
    _k: cython.long  # public (sliding.pxd)
    sat: list  # public (sliding.pxd)
    mixer_sat: list  # public (sliding.pxd)
    _drift: DriftModel
    _g: cython.double  # the airframe's g and mass
    _mass: cython.double
    # per channel: κ1, κ2, μ1, μ2, the sig() core width and the core slopes eps^(μ-1)
    _k1: cython.double[6]
    _k2: cython.double[6]
    _mu1: cython.double[6]
    _mu2: cython.double[6]
    _eps: cython.double[6]
    _sl1: cython.double[6]
    _sl2: cython.double[6]
    # the last step's internals, kept until fill_internals() (update_deferred)
    _ie: cython.double[6]
    _ide: cython.double[6]
    _is: cython.double[6]
    _isig: cython.double[6]
    _iu0: cython.double[6]
    _iu1: cython.double[6]
    _iu: cython.double[6]
    _isat: list
    _isat_thrust: cython.double
    _pending: dict  # the dict the last update_deferred returned, None once filled
    _inames: tuple  # internal_names(), once asked for
    _itemplate: dict  # those names in order (each step's dict starts as its copy)
    _ibuf: cython.double[::1]  # fill_internals' values, in that order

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
        self._k1, self._k2, self._mu1, self._mu2 = self.k1, self.k2, self.mu1, self.mu2
        self._eps = self.eps
        self._sl1 = [e ** (m - 1.0) if e > 0 else 0.0 for e, m in zip(self.eps, self.mu1,
                                                                        strict=True)]
        self._sl2 = [e ** (m - 1.0) if e > 0 else 0.0 for e, m in zip(self.eps, self.mu2,
                                                                        strict=True)]
        self.tilt_max, self.thrust_min, self.thrust_max = limit_values(gains, airframe)
        self.tau_max = torque_limits(airframe)
        cf = gains["command_filter"]
        self.cmd_filter = CommandFilter(float(cf["omega"]), float(cf["zeta"]), dt, 2)
        self.J = (airframe.Jxx, airframe.Jyy, airframe.Jzz)
        self._drift = drift_model(airframe)
        self._g, self._mass = airframe.g, airframe.mass
        self.attitude_target = None
        self._pending = None
        self._ie, self._ide, self._is = [0.0] * 6, [0.0] * 6, [0.0] * 6
        self._isig, self._iu0, self._iu1, self._iu = [0.0] * 6, [0.0] * 6, [0.0] * 6, [0.0] * 6
        self._isat = [0] * 6
        self._inames = None
        self.reset()

    # subclass hooks ----------------------------------------------------------
    @cython.ccall
    def _reset_operators(self) -> None:
        """Forget the memories of the integral term and switching part."""

    @cython.ccall
    def _integral(self, s: list, sat: list) -> list:
        """``Λ D^(β-1) S_I`` per channel at this step (inputs ``S``)."""
        return [0.0] * 6

    @cython.ccall
    def _switching(self, sigma: list, sat: list) -> list:
        """``U1`` per channel at this step (inputs ``σ``)."""
        raise NotImplementedError

    @cython.cfunc
    def _integral_into(self, s: cython.p_double, sat: list, out: cython.p_double
                       ) -> cython.void:
        """:meth:`_integral` of the six ``s`` into ``out``: the step's call. A compiled
        subclass overrides it with the same law on C doubles (FORITSM); here the list hook
        (a Python subclass's)."""
        r = self._integral([s[0], s[1], s[2], s[3], s[4], s[5]], sat)
        i: cython.Py_ssize_t
        for i in range(6):
            out[i] = r[i]

    @cython.cfunc
    def _switching_into(self, sigma: cython.p_double, sat: list, out: cython.p_double
                        ) -> cython.void:
        """:meth:`_switching` of the six ``σ`` into ``out``, as :meth:`_integral_into`."""
        r = self._switching([sigma[0], sigma[1], sigma[2], sigma[3], sigma[4], sigma[5]], sat)
        i: cython.Py_ssize_t
        for i in range(6):
            out[i] = r[i]

    @cython.ccall
    def _own_internal_names(self) -> tuple:
        """The names of a compiled subclass's own internals (after ``e_x`` ... ``sat_psi``)."""
        return ()

    @cython.ccall
    def _take_own_internals(self, out: cython.double[::1], k: cython.Py_ssize_t
                            ) -> cython.Py_ssize_t:
        """Their values into ``out[k:]``, in that order; the index after them."""
        return k

    @cython.ccall
    def _add_internals(self, internals: dict) -> None:
        """A Python subclass's own internals, added to the dict after all the others."""

    @cython.ccall
    def drift(self, vel: tuple, rates: tuple, omega_r: cython.double
              ) -> tuple[cython.double, cython.double, cython.double, cython.double,
                         cython.double, cython.double]:
        """``F``: the known drift of each channel (:func:`model_drift` of the airframe)."""
        return self._drift.terms(vel[0], vel[1], vel[2], rates[0], rates[1], rates[2],
                                 omega_r)

    # -------------------------------------------------------------------------
    def reset(self) -> None:
        self.fill_internals()  # the last step's, if any, from the memories they came from
        self._k = 0
        self.sat = [0] * 6
        self.mixer_sat = [0, 0, 0, 0]
        self.cmd_filter.reset()
        self._reset_operators()

    def set_actuator_feedback(self, directions: Sequence[int]) -> None:
        """The mixer's report of the last step (:class:`fomav.control.base.ControllerBase`)."""
        self.mixer_sat = list(directions)

    @cython.ccall
    def _sat_directions(self) -> list:
        """Own-limit directions of the last step merged with the mixer's report."""
        ms = self.mixer_sat
        own = self.sat
        return [own[0], own[1], own[2] or ms[0], own[3] or ms[1], own[4] or ms[2],
                own[5] or ms[3]]

    def update(self, state: VehicleState, ref: Reference) -> Command:
        """One step of eqs. (53)-(84) for all six channels."""
        return self._step(state, ref, False)

    def update_deferred(self, state: VehicleState, ref: Reference) -> Command:
        """:meth:`update` with the command's internals left empty until :meth:`fill_internals`.

        The values stay in C arrays; the flight controller fills the dict after its
        actuator send (``ControlStack.update(..., defer=True)``,
        :func:`fomav.control.base.defers_internals`).
        """
        return self._step(state, ref, True)

    def internal_names(self) -> tuple:
        """The names of a step's internals, in the order :meth:`take_internals` writes them."""
        if self._inames is None:
            names: tuple = _BASE_NAMES + self._own_internal_names() + ("sat_thrust",)
            self._inames, self._itemplate = names, dict.fromkeys(names, 0.0)
            self._ibuf = array("d", bytes(8 * len(names)))
        return self._inames

    @cython.ccall
    @cython.wraparound(False)  # bounds checked: a short array raises, never overruns
    def take_internals(self, out: cython.double[::1], k: cython.Py_ssize_t
                       ) -> cython.Py_ssize_t:
        """The internals of the last :meth:`update_deferred` into ``out[k:]`` instead of its
        dict (which stays empty), in :meth:`internal_names` order; the index after them.

        The one place their order is written: :meth:`fill_internals` fills the dict
        from here, and the in-process recorder takes them straight into its table.
        """
        if self._pending is None:
            raise ValueError("take_internals: no step's internals to take")
        self._pending = None
        k = _take6(out, k, self._ie)
        k = _take6(out, k, self._ide)
        k = _take6(out, k, self._is)
        k = _take6(out, k, self._isig)
        k = _take6(out, k, self._iu0)
        k = _take6(out, k, self._iu1)
        k = _take6(out, k, self._iu)
        sat: list = self._isat
        i: cython.Py_ssize_t
        for i in range(6):  # sat as -1/0/+1 floats
            out[k + i] = sat[i]
        k = self._take_own_internals(out, k + 6)
        out[k] = self._isat_thrust
        return k + 1

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def fill_internals(self) -> None:
        """Fill the internals of the last :meth:`update_deferred`, as :meth:`update` does."""
        internals: dict = self._pending
        if internals is None:
            return
        names: tuple = self.internal_names()
        buf: cython.double[::1] = self._ibuf
        n: cython.Py_ssize_t = self.take_internals(buf, 0)
        internals.update(self._itemplate)  # all names in order: about half the cost of
        i: cython.Py_ssize_t  # inserting them into an empty dict
        for i in range(n):
            internals[names[i]] = buf[i]
        self._add_internals(internals)

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _step(self, state: VehicleState, ref: Reference, defer: cython.bint) -> Command:
        """:meth:`update`; with ``defer`` the internals wait for :meth:`fill_internals`."""
        if self._pending is not None:  # the last step's, if nobody filled them
            self.fill_internals()
        cf: CommandFilter = self.cmd_filter
        S: Fields = _STATE
        F: Fields = _REF
        euler: tuple = S.get(state, 4)
        if self._k == 0:  # start the command filter at the measured attitude: e_φ(0) = 0
            cf.reset(euler[:2])
        self._k += 1
        fphi: tuple[cython.double, cython.double, cython.double] = cf.output(0)
        fthe: tuple[cython.double, cython.double, cython.double] = cf.output(1)
        vel: tuple = S.get(state, 2)
        rates: tuple = S.get(state, 5)
        # the fields as C doubles (a read is a load: fomav.control.fields)
        px: cython.double
        py: cython.double
        pz: cython.double
        vx: cython.double
        vy: cython.double
        vz: cython.double
        ax: cython.double
        ay: cython.double
        az: cython.double
        ph: cython.double
        th: cython.double
        ps: cython.double
        dph: cython.double
        dth: cython.double
        dps: cython.double
        aph: cython.double
        ath: cython.double
        aps: cython.double
        rpx: cython.double
        rpy: cython.double
        rpz: cython.double
        rvx: cython.double
        rvy: cython.double
        rvz: cython.double
        rax: cython.double
        ray: cython.double
        raz: cython.double
        px, py, pz = S.get(state, 1)
        vx, vy, vz = vel
        ax, ay, az = S.get(state, 3)
        ph, th, ps = euler
        dph, dth, dps = rates
        aph, ath, aps = S.get(state, 6)
        rpx, rpy, rpz = F.get(ref, 0)
        rvx, rvy, rvz = F.get(ref, 1)
        rax, ray, raz = F.get(ref, 2)
        ref_yaw = F.get(ref, 3)  # the object itself into the attitude target
        yaw: cython.double = ref_yaw
        yaw_rate: cython.double = F.get(ref, 4)
        yaw_acc: cython.double = F.get(ref, 5)
        e: cython.double[6] = [px - rpx, py - rpy, pz - rpz,  # (53)-(56)
                               ph - fphi[0], th - fthe[0], wrap_pi(ps - yaw)]
        de: cython.double[6] = [vx - rvx, vy - rvy, vz - rvz,
                                dph - fphi[1], dth - fthe[1], dps - yaw_rate]
        ddr: cython.double[6] = [rax, ray, raz, fphi[2], fthe[2], yaw_acc]
        dde: cython.double[6] = [ax - rax, ay - ray, az - raz,
                                 aph - fphi[2], ath - fthe[2], aps - yaw_acc]
        drift: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                     cython.double] = self.drift(vel, rates, S.get(state, 7))
        fd: cython.double[6] = [drift[0], drift[1], drift[2], drift[3], drift[4], drift[5]]

        nom: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        s: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        i: cython.Py_ssize_t
        a: cython.double
        n1: cython.double
        n2: cython.double
        for i in range(6):
            # κ2 sig(ė)^μ2 + κ1 sig(e)^μ1, sig() inlined (see sig()) for speed
            a = fabs(de[i])
            n2 = a ** self._mu2[i] if a >= self._eps[i] else a * self._sl2[i]
            a = fabs(e[i])
            n1 = a ** self._mu1[i] if a >= self._eps[i] else a * self._sl1[i]
            nom[i] = ((self._k2[i] * n2 if de[i] >= 0.0 else -self._k2[i] * n2)
                      + (self._k1[i] * n1 if e[i] >= 0.0 else -self._k1[i] * n1))
            s[i] = dde[i] + nom[i]  # (57)-(62)
        sat = self._sat_directions()
        integ: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._integral_into(s, sat, integ)
        sigma: cython.double[6] = [s[0] + integ[0], s[1] + integ[1], s[2] + integ[2],
                                   s[3] + integ[3], s[4] + integ[4], s[5] + integ[5]]
        u1: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._switching_into(sigma, sat, u1)  # (22) / (13)
        u0: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        u: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        for i in range(6):
            u0[i] = ddr[i] - fd[i] - nom[i] - integ[i]
            u[i] = u0[i] + u1[i]  # (21), NOTES 1-3

        g: cython.double = self._g
        thrust: cython.double
        phi_d: cython.double
        theta_d: cython.double
        pax: cython.double
        pay: cython.double
        paz: cython.double
        thrust, phi_d, theta_d, pax, pay, paz = _thrust_attitude(
            u[0], u[1], u[2], ps, self._mass, g,
            self.tilt_max, self.thrust_min, self.thrust_max,
        )
        if self.attitude_target is not None:
            phi_d, theta_d, thrust = self.attitude_target
        cf._push_one(0, phi_d)  # cf.push((phi_d, theta_d))
        cf._push_one(1, theta_d)
        jx: cython.double
        jy: cython.double
        jz: cython.double
        lx: cython.double
        ly: cython.double
        lz: cython.double
        jx, jy, jz = self.J
        lx, ly, lz = self.tau_max
        wx: cython.double = jx * u[3]  # τ = J U (76, 79, 82), then the limits
        wy: cython.double = jy * u[4]
        wz: cython.double = jz * u[5]
        tx: cython.double = min(max(wx, -lx), lx)
        ty: cython.double = min(max(wy, -ly), ly)
        tz: cython.double = min(max(wz, -lz), lz)
        own = self.sat = [sat_dir(u[0], pax, g), sat_dir(u[1], pay, g), sat_dir(u[2], paz, g),
                          sat_dir(wx, tx, lx), sat_dir(wy, ty, ly), sat_dir(wz, tz, lz)]
        for i in range(6):  # the internals' values, kept for fill_internals()
            self._ie[i] = e[i]
            self._ide[i] = de[i]
            self._is[i] = s[i]
            self._isig[i] = sigma[i]
            self._iu0[i] = u0[i]
            self._iu1[i] = u1[i]
            self._iu[i] = u[i]
        self._isat = sat
        self._isat_thrust = float(self.mixer_sat[0] != 0 or own[2] != 0)
        internals: dict = {}
        self._pending = internals
        if not defer:
            self.fill_internals()
        C: Fields = _COMMAND
        return C.build(Command, (thrust, (tx, ty, tz), (phi_d, theta_d, ref_yaw), internals))


@cython.cfunc
@cython.inline
@cython.wraparound(False)  # bounds checked (take_internals)
def _take6(out: cython.double[::1], k: cython.Py_ssize_t, values: cython.p_double
           ) -> cython.Py_ssize_t:
    """``out[k:k + 6] = values`` for the six channels; the index after them."""
    i: cython.Py_ssize_t
    for i in range(6):
        out[k + i] = values[i]
    return k + 6
