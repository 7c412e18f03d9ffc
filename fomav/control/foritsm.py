"""FORITSM: fractional-order recursive integral terminal sliding mode (Labbadi et al. 2023).

Eqs. (57)-(84) on all six channels through :class:`CascadedSlidingMode`; this
module adds the two fractional parts, read self-consistently (docs/foritsm.md):

* the integral term ``Λ D^(β-1) S_I`` with ``D^β S_I = sig(S)^α`` (eqs. 16-18,
  63-66): ``S_I = I^β sig(S)^α`` and ``D^(β-1) S_I = I^(1-β) S_I`` with the real
  fractional integrals (NOTES 1 and 7: in exact arithmetic this is
  ``∫ sig(S)^α dt``; we compute it as the paper writes it);
* the switching part ``U1`` of eq. (22)/(27)/(48): ``U1 = s^(λ-1)/(s^λ+T) ε``,
  ``ε = -((Υ_d + Υ_T + ζ_0) sign(σ) + K_f σ)`` (the ``+K_f σ`` inside the bracket
  is the sign that gives ``-K_f σ²`` in eqs. 37-39).

Speed: the three operators (``I^β``, ``I^(1-β)`` and the filter's ``I^λ``) run as
ONE 18-channel :class:`FractionalIntegral` bank (:class:`FractionalBank`). Each
step uses the bank's affine form (the output is ``gain·x + offset`` in the new
input) to chain them within the step, then advances all 18 memories at once.
This is the same arithmetic as two ``FractionalIntegral`` and one
``FractionalFilter`` in series (tests/test_foritsm.py checks it to 1e-12) at
about a third of the cost. Part of the per-step core (mavshared.compiled): the
bank and the two hooks run compiled, on C doubles.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import cython
import numpy as np
from cython.cimports.libc.math import copysign, fabs, isfinite

from fomav.control.airframe import Airframe
from fomav.control.sliding import AXES
from fomav.fractional import FractionalIntegral

if cython.compiled:  # C-level base class and calls (sliding.pxd, fractional/operators.pxd)
    from cython.cimports.cpython.object import PyObject_GenericGetDict
    from cython.cimports.fomav.control.sliding import CascadedSlidingMode, direction
    from cython.cimports.fomav.fractional.operators import _IntegralHistory
else:
    from fomav.control.sliding import CascadedSlidingMode, direction
    from fomav.fractional.operators import _IntegralHistory

_AXIS_BOUNDS: dict[str, tuple[float, float]] = {
    "kappa1": (0.0, 1e4),
    "kappa2": (0.0, 1e4),
    "mu": (0.05, 1.0),
    "sig_eps": (0.0, 10.0),
    "alpha": (0.05, 1.0),
    "beta": (0.05, 0.95),
    "Lambda": (0.0, 1e3),
    "lam": (0.05, 1.0),
    "T": (0.0, 1e3),
    "Upsilon_d": (0.0, 1e3),
    "Upsilon_T": (0.0, 1e3),
    "zeta0": (0.0, 1e3),
    "K_f": (0.0, 1e3),
}

# Gains an optimiser may move (the rest are structure or limits); per axis.
_TUNED = ("kappa1", "kappa2", "mu", "alpha", "Lambda", "lam", "T", "Upsilon_d", "K_f")


@cython.final
@cython.cclass
class FractionalBank:
    """``S_I = I^β x``, ``I^(1-β) S_I`` and ``U1 = s^(λ-1)/(s^λ+T) ε`` for six channels.

    The filter is solved as :class:`fomav.fractional.FractionalFilter` does: applying
    ``I^λ`` to ``D^λ U + T U = D^(λ-1) ε`` gives ``U + T I^λ U = I^1 ε``, implicit
    in ``U_n`` and linear, with ``I^1 ε`` by the trapezoid rule.
    Call :meth:`integrals` then :meth:`filter` once per step, in that order.

    The step's own output needs the memory only as it was before the step; taking
    the step's inputs into it (the bank's history update, and the next step's
    affine coefficients) is :meth:`finish`, which the next step runs if nobody ran
    it before. The SITL flight controller runs it after the actuator frame has
    left (``ControlStack.finish_step``), while the simulator integrates: the same
    operations in the same order, off the critical path.

    ``order`` (the bank's 18 orders), ``T`` and ``dt`` are its configuration (a
    retune keeps the memory only if they are unchanged, fomav.params.live).
    """

    bank = cython.declare(object, visibility="readonly")  # FractionalIntegral, 18 channels
    order = cython.declare(object, visibility="readonly")
    T = cython.declare(object, visibility="readonly")
    dt = cython.declare(cython.double, visibility="readonly")
    _in: object  # the bank's input of the step (x, S_I, U), an ndarray
    _g_arr: object  # the step's affine map of the bank, ndarrays
    _o_arr: object
    _v: cython.double[::1]  # views of the three above
    _g: cython.double[::1]
    _o: cython.double[::1]
    _t: cython.double[6]
    _j: cython.double[6]  # trapezoid I^1 ε
    _e_prev: cython.double[6]
    _half_dt: cython.double
    _n: cython.long
    _pending: cython.bint  # the last step's inputs are not in the memory yet
    _kern: _IntegralHistory  # the bank's compiled history update (None: interpreted)

    def __init__(self, beta: list[float], lam: list[float], T: list[float], dt: float) -> None:
        self.dt = dt
        self.bank = FractionalIntegral([*beta, *(1.0 - b for b in beta), *lam], dt, channels=18)
        self.order = self.bank.order
        self.T = np.array(T, dtype=float)
        self._t = self.T.tolist()
        self._half_dt = 0.5 * dt
        self._in = np.zeros(18)
        self._g_arr, self._o_arr = np.zeros(18), np.zeros(18)
        # Compiled, a step works on views of these three arrays; interpreted, on lists
        # copied to and from them (there a list's item costs a fifth of an array's).
        if cython.compiled:
            self._v, self._g, self._o = self._in, self._g_arr, self._o_arr
        else:
            self._v = [0.0] * 18
        self._kern = self.bank._history()
        self.reset()

    def reset(self) -> None:
        self.bank.reset()
        self._j = [0.0] * 6
        self._e_prev = [0.0] * 6
        self._n = 0
        self._pending = False
        self._coefficients()

    @cython.ccall
    def finish(self) -> None:
        """Take the last step's inputs into the memory; prepare the next step's affine map."""
        if self._pending:
            self._pending = False
            kern: _IntegralHistory = self._kern
            if kern is not None:  # compiled: the input is finite (filter_list checked it)
                bank = self.bank
                n: cython.long = bank._n
                kern.take_affine(self._v, n, self._g, self._o)
                bank._n = n + 1
                return
            if not cython.compiled:
                self._in[:] = self._v
            self.bank.advance(self._in)
            self._coefficients()

    @cython.cfunc
    def _coefficients(self) -> cython.void:
        """The coming step's output is ``g·input + o`` per channel (the bank's affine form)."""
        self.bank.affine(out=(self._g_arr, self._o_arr))
        if not cython.compiled:
            self._g, self._o = self._g_arr.tolist(), self._o_arr.tolist()

    def integrals(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(S_I, I^(1-β) S_I)`` at this step for the input ``x = sig(S)^α``."""
        s_i, inner = self.integrals_list([float(v) for v in x])
        return np.array(s_i), np.array(inner)

    def filter(self, eps: np.ndarray) -> np.ndarray:
        """``U1`` at this step for the filter input ``ε``; advances the bank."""
        return np.array(self.filter_list([float(v) for v in eps]))

    @cython.ccall
    def integrals_list(self, x: list) -> tuple:
        """:meth:`integrals` on and to plain lists."""
        xc: cython.double[6] = [x[0], x[1], x[2], x[3], x[4], x[5]]
        s_i: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        inner: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._integrals_into(xc, s_i, inner)
        return ([s_i[0], s_i[1], s_i[2], s_i[3], s_i[4], s_i[5]],
                [inner[0], inner[1], inner[2], inner[3], inner[4], inner[5]])

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _integrals_into(self, x: cython.p_double, s_i: cython.p_double,
                        inner: cython.p_double) -> cython.void:
        """:meth:`integrals` on six doubles into ``s_i`` and ``inner`` (the controller's path)."""
        self.finish()  # if the caller did not: the memory and this step's g, o
        g, o, v = self._g, self._o, self._v
        i: cython.Py_ssize_t
        xi: cython.double
        si: cython.double
        for i in range(6):
            xi = x[i]
            si = g[i] * xi + o[i]
            s_i[i] = si
            inner[i] = g[6 + i] * si + o[6 + i]
            v[i] = xi
            v[6 + i] = si

    @cython.ccall
    def filter_list(self, eps: list) -> list:
        """:meth:`filter` on and to plain lists; advances the bank."""
        ec: cython.double[6] = [eps[0], eps[1], eps[2], eps[3], eps[4], eps[5]]
        u: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._filter_into(ec, u)
        return [u[0], u[1], u[2], u[3], u[4], u[5]]

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def _filter_into(self, eps: cython.p_double, u: cython.p_double) -> cython.void:
        """:meth:`filter` on six doubles into ``u`` (the controller's path); advances the bank."""
        g, o, v = self._g, self._o, self._v
        i: cython.Py_ssize_t
        ei: cython.double
        ui: cython.double
        h: cython.double = self._half_dt
        finite: cython.bint = True
        for i in range(6):
            ei = eps[i]
            if self._n > 0:
                self._j[i] = self._j[i] + h * (self._e_prev[i] + ei)
            ui = (self._j[i] - self._t[i] * o[12 + i]) / (1.0 + self._t[i] * g[12 + i])
            u[i] = ui
            v[12 + i] = ui
            self._e_prev[i] = ei
        for i in range(18):
            finite = finite and isfinite(v[i])
        if not finite:  # as the bank's step would
            raise ValueError(f"input must be finite, got {list(v)}")
        self._pending = True  # into the memory at finish(); the output came from affine()
        self._n += 1


@cython.cclass
class Foritsm(CascadedSlidingMode):
    """FORITSM on x, y, z, φ, θ, ψ; gains in ``gains/foritsm.yaml``.

    A compiled subclass of :class:`CascadedSlidingMode` (its hooks are C calls);
    a user's Python subclass may override any of them.
    """

    name: ClassVar[str] = "foritsm"
    DEFERS_INTERNALS = True  # fomav.control.base.defers_internals (a C bool if annotated)
    AXIS_BOUNDS = _AXIS_BOUNDS
    TUNED = _TUNED

    alpha = cython.declare(list, visibility="public")
    beta = cython.declare(list, visibility="public")
    lam_ = cython.declare(list, visibility="public")  # Λ
    lam = cython.declare(list, visibility="public")  # λ
    T = cython.declare(list, visibility="public")
    gain_sw = cython.declare(list, visibility="public")  # Υ_d + Υ_T + ζ_0
    kf = cython.declare(list, visibility="public")
    # an instance dict, as a Python class has: tests and users set attributes on one
    __dict__: dict
    # the memories a retune carries over (fomav.params.live)
    _ops = cython.declare(FractionalBank, visibility="public")
    _s_i = cython.declare(list, visibility="public")
    # per channel: α, the core width of sig() and its slope eps^(α-1) (see sig()); Λ, the
    # switching gain and K_f
    _alpha: cython.double[6]
    _sig_eps: cython.double[6]
    _slope: cython.double[6]
    _lam_c: cython.double[6]
    _gsw: cython.double[6]
    _kf: cython.double[6]
    _hooks_type: object  # the class _hooks_py was found for
    _hooks_py: cython.bint  # it overrides _integral or _switching in Python

    def __init__(self, airframe: Airframe, gains: Mapping[str, Any], dt: float) -> None:
        self._hooks_type = None
        ax = [gains["axes"][a] for a in AXES]
        self.alpha = [float(g["alpha"]) for g in ax]
        self.beta = [float(g["beta"]) for g in ax]
        self.lam_ = [float(g["Lambda"]) for g in ax]
        self.lam = [float(g["lam"]) for g in ax]
        self.T = [float(g["T"]) for g in ax]
        self.gain_sw = [float(g["Upsilon_d"]) + float(g["Upsilon_T"]) + float(g["zeta0"])
                        for g in ax]
        self.kf = [float(g["K_f"]) for g in ax]
        self._ops = FractionalBank(self.beta, self.lam, self.T, dt)
        self._s_i = [0.0] * 6
        super().__init__(airframe, gains, dt)
        self._alpha, self._sig_eps = self.alpha, self.eps
        self._slope = [e ** (a - 1.0) if e > 0 else 0.0
                       for a, e in zip(self.alpha, self.eps, strict=True)]
        self._lam_c, self._gsw, self._kf = self.lam_, self.gain_sw, self.kf

    @cython.ccall
    def _reset_operators(self) -> None:
        self._ops.reset()
        self._s_i[:] = [0.0] * 6

    def finish_step(self) -> None:
        """This step's work that only the next step needs (:meth:`FractionalBank.finish`)."""
        self._ops.finish()

    @cython.cfunc
    def _python_hooks(self) -> cython.bint:
        """Whether a Python subclass or the instance itself overrides :meth:`_integral` or
        :meth:`_switching` (then the step calls those, on lists)."""
        t = type(self)
        if t is not self._hooks_type:  # the class's answer, once
            self._hooks_type = t
            self._hooks_py = (t._integral is not _INTEGRAL
                              or t._switching is not _SWITCHING)
        if self._hooks_py:
            return True
        d: dict = PyObject_GenericGetDict(self, cython.NULL) if cython.compiled else self.__dict__
        return len(d) != 0 and ("_integral" in d or "_switching" in d)

    @cython.cfunc
    def _integral_into(self, s: cython.p_double, sat: list, out: cython.p_double
                       ) -> cython.void:
        if self._python_hooks():
            CascadedSlidingMode._integral_into(self, s, sat, out)
        else:
            self._integral_c(s, sat, out)

    @cython.cfunc
    def _switching_into(self, sigma: cython.p_double, sat: list, out: cython.p_double
                        ) -> cython.void:
        if self._python_hooks():
            CascadedSlidingMode._switching_into(self, sigma, sat, out)
        else:
            self._switching_c(sigma, sat, out)

    @cython.ccall
    def _integral(self, s: list, sat: list) -> list:
        """``Λ I^(1-β) S_I`` with ``S_I = I^β sig(S)^α`` (eqs. 17, 65-66; NOTES 1, 7)."""
        sc: cython.double[6] = [s[0], s[1], s[2], s[3], s[4], s[5]]
        out: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._integral_c(sc, sat, out)
        return [out[0], out[1], out[2], out[3], out[4], out[5]]

    @cython.cfunc
    def _integral_c(self, s: cython.p_double, sat: list, out: cython.p_double) -> cython.void:
        """:meth:`_integral` on C doubles into ``out``.

        Anti-windup: an input that would push a saturated channel further
        (it enters U0 with a minus sign) is replaced by 0.
        """
        x: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        i: cython.Py_ssize_t
        si: cython.double
        a: cython.double
        v: cython.double
        d: cython.double
        for i in range(6):
            si = s[i]  # sig(S)^α, inlined (see sig())
            a = fabs(si)
            if a >= self._sig_eps[i]:
                v = a ** self._alpha[i]
                v = copysign(v, si)
            else:
                v = si * self._slope[i]
            d = direction(sat[i])
            x[i] = v if v * d >= 0.0 else 0.0
        s_i: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        j: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._ops._integrals_into(x, s_i, j)
        keep: list = self._s_i  # in place: a retune may hold the list
        for i in range(6):
            keep[i] = s_i[i]
        for i in range(6):
            v = j[i]
            out[i] = self._lam_c[i] * v

    @cython.ccall
    def _switching(self, sigma: list, sat: list) -> list:
        """``U1 = s^(λ-1)/(s^λ+T) ε``, ``ε = -((Υ_d+Υ_T+ζ_0) sign σ + K_f σ)`` (eqs. 22, 48)."""
        sc: cython.double[6] = [sigma[0], sigma[1], sigma[2], sigma[3], sigma[4], sigma[5]]
        out: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._switching_c(sc, sat, out)
        return [out[0], out[1], out[2], out[3], out[4], out[5]]

    @cython.cfunc
    def _switching_c(self, sigma: cython.p_double, sat: list, out: cython.p_double
                     ) -> cython.void:
        """:meth:`_switching` on C doubles into ``out``."""
        x: cython.double[6] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        i: cython.Py_ssize_t
        si: cython.double
        v: cython.double
        d: cython.double
        for i in range(6):
            si = sigma[i]
            v = -(self._gsw[i] * (1.0 if si > 0.0 else (-1.0 if si < 0.0 else 0.0))
                  + self._kf[i] * si)
            d = direction(sat[i])
            x[i] = v if v * d <= 0.0 else 0.0
        self._ops._filter_into(x, out)

    @cython.ccall
    def _own_internal_names(self) -> tuple:
        """``SI_x ... SI_psi`` (``S_I``) after the base names."""
        return _SI_NAMES

    @cython.ccall
    @cython.wraparound(False)  # bounds checked: a short array raises, never overruns
    def _take_own_internals(self, out: cython.double[::1], k: cython.Py_ssize_t
                            ) -> cython.Py_ssize_t:
        s_i: list = self._s_i
        i: cython.Py_ssize_t
        for i in range(6):
            out[k + i] = s_i[i]
        return k + 6


_SI_NAMES: tuple[str, ...] = tuple(f"SI_{a}" for a in AXES)
# the compiled hooks, to tell a Python override from them (Foritsm._python_hooks)
_INTEGRAL = vars(Foritsm)["_integral"]  # (compiled, Foritsm._integral names the C method)
_SWITCHING = vars(Foritsm)["_switching"]
