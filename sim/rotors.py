"""Rotors and motors: command mapping, first-order lag, saturation, mixing to (T, τ, Ω_r).

THE command mapping (the flight controller's mixer inverts exactly this)::

    ω_c = ω_min + u (ω_max − ω_min),   u in [0, 1] (clipped; NaN reads as 0)

Motor lag ``ω̇ = (ω_c − ω)/τ_m``. With ``ω_c`` held over a step its exact
solution is ``ω(t0+h) = ω_c + (ω(t0) − ω_c) e^(−h/τ_m)``; since ``ω_c`` and
``ω(t0)`` both lie in ``[ω_min, ω_max]`` so does every ``ω(t)``: that is the
rotor-speed saturation.

Mixing from the layout geometry (body FLU, rotors in the z = 0 plane, thrust
``F_i = b ω_i²`` along +z body): the torque ``r_i × F_i = (y_i F_i, −x_i F_i, 0)``
plus the reaction torque ``−spin_i d ω_i²`` about z, so ::

    T = Σ b ω_i²,  τ_φ = Σ b y_i ω_i²,  τ_θ = −Σ b x_i ω_i²,  τ_ψ = −Σ spin_i d ω_i²
    Ω_r = Σ −spin_i ω_i        (eq. 49's gyroscopic term, vehicle-file definition)
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence

import cython
import numpy as np

from sim.vehicle import MAX_ROTORS, VehicleParams

Wrench = tuple[float, float, float, float, float]  # T, τφ, τθ, τψ, Ω_r


def clip_command(u: float) -> float:
    """Clip a normalised motor command to [0, 1]; NaN reads as 0 (motor off)."""
    return min(max(0.0, u), 1.0)  # max(0.0, nan) is 0.0


def command_to_omega(u: float, p: VehicleParams) -> float:
    """Commanded rotor speed ``ω_c = ω_min + u (ω_max − ω_min)``, rad/s (u clipped)."""
    return p.omega_min + clip_command(u) * (p.omega_max - p.omega_min)


def omega_to_command(omega: float, p: VehicleParams) -> float:
    """Inverse of :func:`command_to_omega` (what a mixer sends for a wanted ω), clipped."""
    return clip_command((omega - p.omega_min) / (p.omega_max - p.omega_min))


def hover_command(p: VehicleParams) -> float:
    """The equal command of every motor that carries the weight."""
    return omega_to_command(p.hover_omega, p)


def lag_factor(h: float, tau: float) -> float:
    """``e^(−h/τ_m)``: fraction of the speed error left after ``h`` s (0 when τ_m = 0)."""
    return math.exp(-h / tau) if tau > 0.0 else 0.0


def allocation_matrix(p: VehicleParams) -> np.ndarray:
    """``M`` with ``(T, τφ, τθ, τψ) = M (ω_1², ..., ω_n²)`` (4 x n)."""
    return np.array([
        [p.b for _ in p.rotors],
        [p.b * r.y for r in p.rotors],
        [-p.b * r.x for r in p.rotors],
        [-p.d * r.spin for r in p.rotors],
    ])


def allocate(p: VehicleParams, thrust: float, torques: Sequence[float]) -> list[float]:
    """Squared rotor speeds that produce ``(T, τ)``: exact for 4 rotors, least-norm beyond.

    Not clipped: a value outside ``[ω_min², ω_max²]`` means the wrench is not reachable.
    """
    m = allocation_matrix(p)
    w2 = np.linalg.pinv(m) @ np.array([thrust, *torques], dtype=float)
    return [float(v) for v in w2]


def hover_speeds(p: VehicleParams) -> list[float]:
    """Rotor speeds for ``T = m g`` and zero torque (equal speeds for a symmetric layout)."""
    equal = [p.hover_omega] * len(p.rotors)
    _, tp, tt, ts, _ = make_wrench(p)(equal)
    if max(abs(tp), abs(tt), abs(ts)) <= 1e-12 * p.mass * p.g:
        return equal  # symmetric layout: exact, no round-off from the pseudo-inverse
    w2 = allocate(p, p.mass * p.g, (0.0, 0.0, 0.0))
    if min(w2) < p.omega_min**2 or max(w2) > p.omega_max**2:
        raise ValueError(f"vehicle {p.name!r} cannot hover within its rotor limits")
    return [math.sqrt(v) for v in w2]


def make_wrench(p: VehicleParams, efficiency: Sequence[float] | None = None) -> RotorWrench:
    """A fast callable rotor speeds -> ``(T, τφ, τθ, τψ, Ω_r)`` for this layout.

    It runs three times per RK4 step. ``efficiency`` (sim/events.py, motor
    degradation) scales rotor i's thrust and reaction torque, ``e_i b ω_i²`` and
    ``e_i d ω_i²``; ``Ω_r`` is kinematic and stays.
    """
    return RotorWrench(p, efficiency)


@cython.final
@cython.cclass
class RotorWrench:
    """``(T, τφ, τθ, τψ, Ω_r)`` of rotor speeds ``ω``: the mixing equations of the module doc.

    Sums run rotor by rotor, left to right; without an efficiency the thrust is
    ``b Σ ω_i²``, with one ``Σ (e_i b) ω_i²``.
    """

    n: cython.Py_ssize_t
    b: cython.double
    scaled: cython.bint  # an efficiency other than 1 on some rotor
    cb: cython.double[16]  # per rotor (MAX_ROTORS), zero beyond n
    cy: cython.double[16]
    cx: cython.double[16]
    cz: cython.double[16]
    cg: cython.double[16]

    def __init__(self, p: VehicleParams, efficiency: Sequence[float] | None = None) -> None:
        b, d = p.b, p.d
        n = len(p.rotors)
        eff = [1.0] * n if efficiency is None else [float(e) for e in efficiency]
        if len(eff) != n:
            raise ValueError(f"efficiency takes {n} values, got {len(eff)}")
        if n > MAX_ROTORS:
            raise ValueError(f"at most {MAX_ROTORS} rotors, got {n}")
        self.n = n
        self.b = b
        self.scaled = any(e != 1.0 for e in eff)
        pad = [0.0] * (MAX_ROTORS - n)
        self.cb = [b * e for e in eff] + pad
        self.cy = [b * e * r.y for r, e in zip(p.rotors, eff, strict=True)] + pad
        self.cx = [-b * e * r.x for r, e in zip(p.rotors, eff, strict=True)] + pad
        self.cz = [-d * e * r.spin for r, e in zip(p.rotors, eff, strict=True)] + pad
        self.cg = [float(-r.spin) for r in p.rotors] + pad

    def __call__(self, w: Sequence[float]) -> Wrench:
        return self.of(w)

    @cython.ccall
    def of(self, w: Sequence[float]) -> tuple[cython.double, cython.double, cython.double,
                                               cython.double, cython.double]:
        """The wrench of rotor speeds ``w`` (one value per rotor)."""
        if len(w) != self.n:
            raise ValueError(f"takes {self.n} rotor speeds, got {len(w)}")
        return self.of_speeds(array("d", w))

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def of_speeds(self, w: cython.double[::1]) -> tuple[
            cython.double, cython.double, cython.double, cython.double, cython.double]:
        """:meth:`of` on C doubles (the model's rotor speeds, three times an RK4 step)."""
        i: cython.Py_ssize_t
        wi: cython.double
        a: cython.double
        t: cython.double = 0.0
        tp: cython.double = 0.0
        tq: cython.double = 0.0
        tr: cython.double = 0.0
        om: cython.double = 0.0
        for i in range(self.n):
            wi = w[i]
            a = wi * wi
            t = t + self.cb[i] * a if self.scaled else t + a
            tp = tp + self.cy[i] * a if i else self.cy[i] * a
            tq = tq + self.cx[i] * a if i else self.cx[i] * a
            tr = tr + self.cz[i] * a if i else self.cz[i] * a
            om = om + self.cg[i] * wi if i else self.cg[i] * wi
        if not self.scaled:
            t = self.b * t
        return t, tp, tq, tr, om


def headroom(p: VehicleParams, thrust: np.ndarray, torques: np.ndarray) -> np.ndarray:
    """Per wrench sample, how far the needed ``ω_i²`` stay inside ``[ω_min², ω_max²]``.

    The smallest distance to either limit over the rotors, as a fraction of
    ``ω_max²``: ``< 0`` means the wrench cannot be produced. ``thrust`` (n,),
    ``torques`` (n, 3).
    """
    wrench = np.column_stack([np.asarray(thrust, dtype=float), np.asarray(torques, dtype=float)])
    w2 = wrench @ np.linalg.pinv(allocation_matrix(p)).T
    lo, hi = p.omega_min**2, p.omega_max**2
    return np.minimum(w2 - lo, hi - w2).min(axis=1) / hi


def rejection_headroom(p: VehicleParams, dist: np.ndarray) -> np.ndarray:
    """:func:`headroom` of the wrench that holds the vehicle still against ``D`` (n, 6).

    At rest (no drag) eq. (49) needs the thrust vector ``m (−D_x, −D_y, g − D_z)``
    and the torques ``−J D_η``; a reference trajectory needs more on top.
    """
    d = np.asarray(dist, dtype=float)
    thrust = p.mass * np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + (p.g - d[:, 2]) ** 2)
    torques = -d[:, 3:6] * np.array([p.Jxx, p.Jyy, p.Jzz])
    return headroom(p, thrust, torques)
