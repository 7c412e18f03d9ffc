"""Control allocation: ``(T, τφ, τθ, τψ)`` -> normalised motor commands ``u ∈ [0, 1]``.

The geometry is the simulator's, read from the same vehicle file: rotor ``i``
at body FLU ``(x_i, y_i)`` with spin ``s_i`` gives thrust ``f_i = b ω_i²`` along
body z, torque ``r_i × f_i e_z = (y_i f_i, −x_i f_i, 0)`` and reaction torque
``−s_i d ω_i² = −s_i (d/b) f_i`` about z. The allocation matrix ``A`` maps
``f`` to ``(T, τφ, τθ, τψ)``; its (pseudo-)inverse gives ``f``, then
``ω_i = sqrt(f_i/b)`` and ``u_i = (ω_i − ω_min)/(ω_max − ω_min)``, the exact
inverse of the simulator's ``ω_c = ω_min + u (ω_max − ω_min)``.

Saturation by priority, as PX4's allocator does without air-mode: roll/pitch
first (scaled down together only if no collective thrust can fit them), then
thrust (clamped to what is left), then yaw (scaled to what is left). The
result says what was achieved and which parts were cut. Part of the per-step
core (mavshared.compiled): the common, unsaturated case runs on C doubles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cython
import numpy as np
from cython.cimports.libc.math import sqrt

from fomav.control.airframe import Airframe


@cython.final
@cython.cclass
class MixResult:
    """Motor commands and what they achieve; ``direction`` is sign(wanted − achieved)."""

    motors: list  # public (mixer.pxd)
    omega: list  # public (mixer.pxd): commanded rotor speeds ω_c, rad/s
    achieved: tuple  # public (mixer.pxd): T, τφ, τθ, τψ
    direction: tuple  # public (mixer.pxd)
    sat_roll_pitch: cython.bint  # public (mixer.pxd)
    sat_thrust: cython.bint  # public (mixer.pxd)
    sat_yaw: cython.bint  # public (mixer.pxd)

    @cython.annotation_typing(False)
    def __init__(self, motors: list[float], omega: list[float],
                 achieved: tuple[float, float, float, float],
                 direction: tuple[int, int, int, int], sat_roll_pitch: bool, sat_thrust: bool,
                 sat_yaw: bool) -> None:
        self.motors, self.omega, self.achieved, self.direction = motors, omega, achieved, \
            direction
        self.sat_roll_pitch, self.sat_thrust, self.sat_yaw = sat_roll_pitch, sat_thrust, sat_yaw

    def __repr__(self) -> str:
        return (f"MixResult(motors={self.motors!r}, omega={self.omega!r}, "
                f"achieved={self.achieved!r}, direction={self.direction!r}, "
                f"sat_roll_pitch={self.sat_roll_pitch!r}, sat_thrust={self.sat_thrust!r}, "
                f"sat_yaw={self.sat_yaw!r})")


@cython.cfunc
def _result(motors: list, omega: list, achieved: tuple, direction: tuple,
            sat_roll_pitch: cython.bint, sat_thrust: cython.bint, sat_yaw: cython.bint
            ) -> MixResult:
    """``MixResult(...)`` without the call through its Python ``__init__`` (the step's)."""
    if not cython.compiled:
        return MixResult(motors, omega, achieved, direction, sat_roll_pitch, sat_thrust,
                         sat_yaw)
    r: MixResult = MixResult.__new__(MixResult)
    r.motors, r.omega, r.achieved, r.direction = motors, omega, achieved, direction
    r.sat_roll_pitch, r.sat_thrust, r.sat_yaw = sat_roll_pitch, sat_thrust, sat_yaw
    return r


def allocation_matrix(af: Airframe) -> np.ndarray:
    """``A`` (4 × n): rotor thrusts ``f`` -> ``(T, τφ, τθ, τψ)``."""
    k = af.d / af.b
    return np.array([
        [1.0 for _ in af.rotors],
        [r.y for r in af.rotors],
        [-r.x for r in af.rotors],
        [-r.spin * k for r in af.rotors],
    ])


def _interval(base: list[float], v: list[float], lo: float, hi: float) -> tuple[float, float]:
    """Range of ``c`` with ``lo <= base_i + c v_i <= hi`` for all i (may be empty: cmin > cmax)."""
    cmin, cmax = -math.inf, math.inf
    for b, w in zip(base, v, strict=True):
        if w > 1e-15:
            cmin = max(cmin, (lo - b) / w)
            cmax = min(cmax, (hi - b) / w)
        elif w < -1e-15:
            cmin = max(cmin, (hi - b) / w)
            cmax = min(cmax, (lo - b) / w)
        elif not lo <= b <= hi:
            return math.inf, -math.inf
    return cmin, cmax


def _sign(wanted: float, achieved: float, scale: float) -> int:
    tol = 1e-9 * (abs(wanted) + scale)
    return 1 if wanted - achieved > tol else (-1 if achieved - wanted > tol else 0)


@cython.final
@cython.cclass
class Mixer:
    """Allocator for one airframe; :meth:`mix` per step, :meth:`forward` for checks."""

    af: object  # readonly (mixer.pxd)
    n: cython.Py_ssize_t  # readonly (mixer.pxd)
    f_min: cython.double  # readonly (mixer.pxd)
    f_max: cython.double  # readonly (mixer.pxd)
    _a: list  # A's rows
    _cols: list  # the pseudo-inverse's columns (T, τφ, τθ, τψ)
    _scale: tuple
    _rows: list  # per rotor, the pseudo-inverse's row (c_t, c_r, c_p, c_y): mix()'s one pass
    _inv_span: cython.double
    _inv_b: cython.double
    _wmin: cython.double

    def __init__(self, airframe: Airframe) -> None:
        self.af = airframe
        self.n = len(airframe.rotors)
        a = allocation_matrix(airframe)
        self._a = a.tolist()
        pinv = np.linalg.pinv(a)  # n × 4, exact inverse for 4 rotors
        self._cols = [pinv[:, j].tolist() for j in range(4)]
        self.f_min = airframe.b * airframe.omega_min**2
        self.f_max = airframe.b * airframe.omega_max**2
        self._scale = (self.n * self.f_max, *(sum(abs(c) for c in row) * self.f_max
                                              for row in self._a[1:]))
        self._rows = list(zip(*self._cols, strict=True))
        self._inv_span = 1.0 / (airframe.omega_max - airframe.omega_min)
        self._inv_b = 1.0 / airframe.b
        self._wmin = airframe.omega_min

    def forward(self, motors: Sequence[float]) -> tuple[float, float, float, float]:
        """``u`` -> ``(T, τφ, τθ, τψ)`` at steady rotor speed (the simulator's map)."""
        af = self.af
        span = af.omega_max - af.omega_min
        f = [af.b * (af.omega_min + u * span) ** 2 for u in motors]
        return tuple(sum(row[i] * f[i] for i in range(self.n)) for row in self._a)  # type: ignore[return-value]

    def _roll_pitch_scale(self, r: list[float], t: list[float]) -> float:
        """Largest ``s <= 1`` for which some thrust fits ``s r + c t`` in ``[f_min, f_max]``."""
        lo, hi, s = self.f_min, self.f_max, 1.0
        for i in range(self.n):
            for j in range(self.n):
                d = r[j] / t[j] - r[i] / t[i]
                if d > 1e-15:
                    s = min(s, (hi / t[j] - lo / t[i]) / d)
        return max(s, 0.0)

    @cython.ccall
    def mix(self, thrust: cython.double, torque: Sequence[float]) -> MixResult:
        """Allocate with priority roll/pitch > thrust > yaw."""
        tp: cython.double
        tt: cython.double
        ty: cython.double
        tp, tt, ty = torque
        t: cython.double = thrust
        n: cython.Py_ssize_t = self.n
        i: cython.Py_ssize_t
        fi: cython.double
        lo: cython.double = 0.0
        hi: cython.double = 0.0
        ct: cython.double
        cr: cython.double
        cp: cython.double
        cy: cython.double
        rows: list = self._rows
        f: list = [0.0] * n
        for i in range(n):
            ct, cr, cp, cy = rows[i]
            fi = t * ct + tp * cr + tt * cp + ty * cy
            f[i] = fi
            if i == 0:
                lo = hi = fi
            else:  # min(f), max(f): a NaN first value stays (so the check below fails)
                if fi < lo:
                    lo = fi
                if fi > hi:
                    hi = fi
        if self.f_min <= lo and hi <= self.f_max:  # the common case: reachable as asked
            omega: list = [0.0] * n
            motors: list = [0.0] * n
            w: cython.double
            m: cython.double
            for i in range(n):
                fi = f[i]
                w = sqrt(fi * self._inv_b)
                omega[i] = w
                m = (w - self._wmin) * self._inv_span
                # clip to [0, 1] (round-off at the limits; NaN stays NaN)
                motors[i] = m if 0.0 <= m <= 1.0 else min(max(m, 0.0), 1.0)
            return _result(motors, omega, (thrust, tp, tt, ty), (0, 0, 0, 0), False, False,
                           False)
        return self._mix_saturated(thrust, torque)

    def _mix_saturated(self, thrust: float, torque: Sequence[float]) -> MixResult:
        """The priority allocation when the plain inverse leaves ``[f_min, f_max]``."""
        c_t, c_r, c_p, c_y = self._cols
        n, lo, hi = self.n, self.f_min, self.f_max
        r = [torque[0] * c_r[i] + torque[1] * c_p[i] for i in range(n)]
        s = self._roll_pitch_scale(r, c_t)
        if s < 1.0:
            r = [s * x for x in r]
        cmin, cmax = _interval(r, c_t, lo, hi)
        t_ach = min(max(thrust, cmin), cmax) if cmin <= cmax else 0.5 * (cmin + cmax)
        base = [r[i] + t_ach * c_t[i] for i in range(n)]
        yaw_dir = [torque[2] * c_y[i] for i in range(n)]
        kmin, kmax = _interval(base, yaw_dir, lo, hi)
        k = min(max(1.0, kmin), kmax) if kmin <= kmax else 0.0
        k = max(0.0, min(1.0, k))
        f = [base[i] + k * yaw_dir[i] for i in range(n)]
        af = self.af
        span = af.omega_max - af.omega_min
        omega = [math.sqrt(min(max(fi, lo), hi) / af.b) for fi in f]
        motors = [min(max((w - af.omega_min) / span, 0.0), 1.0) for w in omega]
        fc = [af.b * w * w for w in omega]
        ach = tuple(sum(row[i] * fc[i] for i in range(n)) for row in self._a)
        wanted = (thrust, torque[0], torque[1], torque[2])
        direction = tuple(_sign(wanted[j], ach[j], self._scale[j]) for j in range(4))
        return _result(motors, omega, ach, direction,  # type: ignore[arg-type]
                       s < 1.0, direction[0] != 0, k < 1.0)
