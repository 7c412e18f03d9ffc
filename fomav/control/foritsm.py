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
about a third of the cost.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from fomav.control.airframe import Airframe
from fomav.control.sliding import AXES, CascadedSlidingMode, _gen_internals_dict
from fomav.fractional import FractionalIntegral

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


class FractionalBank:
    """``S_I = I^β x``, ``I^(1-β) S_I`` and ``U1 = s^(λ-1)/(s^λ+T) ε`` for six channels.

    The filter is solved as :class:`fomav.fractional.FractionalFilter` does: applying
    ``I^λ`` to ``D^λ U + T U = D^(λ-1) ε`` gives ``U + T I^λ U = I^1 ε``, implicit
    in ``U_n`` and linear, with ``I^1 ε`` by the trapezoid rule.
    Call :meth:`integrals` then :meth:`filter` once per step, in that order.

    The step's own output needs the memory only as it was before the step; taking
    the step's inputs into it (the numpy history update, and the next step's
    affine coefficients) is :meth:`finish`, which the next step runs if nobody ran
    it before. The SITL flight controller runs it after the actuator frame has
    left (``ControlStack.finish_step``), while the simulator integrates: the same
    operations in the same order, off the critical path.

    Speed: the per-channel chaining is plain-float arithmetic on lists (numpy on
    6-element vectors costs ~1 µs per operation); numpy runs only the 18 × K
    history update of the bank. The arithmetic, operation for operation, is that
    of the numpy form (same roundings, bit-identical results).
    """

    def __init__(self, beta: list[float], lam: list[float], T: list[float], dt: float) -> None:
        self.dt = dt
        self.bank = FractionalIntegral([*beta, *(1.0 - b for b in beta), *lam], dt, channels=18)
        self.T = np.array(T, dtype=float)
        self._t = self.T.tolist()
        self._half_dt = 0.5 * dt
        self._in = np.zeros(18)  # the bank's input, reused every step
        self.reset()

    def reset(self) -> None:
        self.bank.reset()
        self._j = [0.0] * 6  # trapezoid I^1 ε
        self._e_prev = [0.0] * 6
        self._vals = [0.0] * 18  # this step's bank input: x, S_I, U
        self._n = 0
        self._pending = False  # the last step's inputs are not in the memory yet
        self._coefficients()

    def _coefficients(self) -> None:
        """The coming step's output is ``g·input + o`` per channel (the bank's affine form)."""
        g, o = self.bank.affine()
        self._g: list[float] = g.tolist()
        self._o: list[float] = o.tolist()

    def finish(self) -> None:
        """Take the last step's inputs into the memory; prepare the next step's affine map."""
        if self._pending:
            self._pending = False
            self.bank.advance(self._in)
            self._coefficients()

    def integrals(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(S_I, I^(1-β) S_I)`` at this step for the input ``x = sig(S)^α``."""
        s_i, inner = self.integrals_list([float(v) for v in x])
        return np.array(s_i), np.array(inner)

    def filter(self, eps: np.ndarray) -> np.ndarray:
        """``U1`` at this step for the filter input ``ε``; advances the bank."""
        return np.array(self.filter_list([float(v) for v in eps]))

    def integrals_list(self, x: list[float]) -> tuple[list[float], list[float]]:
        """:meth:`integrals` on and to plain lists (the controller's path)."""
        self.finish()  # if the caller did not: the memory and this step's g, o
        g, o = self._g, self._o
        s_i = [g[0] * x[0] + o[0], g[1] * x[1] + o[1], g[2] * x[2] + o[2],
               g[3] * x[3] + o[3], g[4] * x[4] + o[4], g[5] * x[5] + o[5]]
        inner = [g[6] * s_i[0] + o[6], g[7] * s_i[1] + o[7], g[8] * s_i[2] + o[8],
                 g[9] * s_i[3] + o[9], g[10] * s_i[4] + o[10], g[11] * s_i[5] + o[11]]
        v = self._vals
        v[0:6] = x
        v[6:12] = s_i
        return s_i, inner

    def filter_list(self, eps: list[float]) -> list[float]:
        """:meth:`filter` on and to plain lists; advances the bank."""
        j, t, g, o = self._j, self._t, self._g, self._o
        if self._n > 0:
            h, ep = self._half_dt, self._e_prev
            j = self._j = [j[0] + h * (ep[0] + eps[0]), j[1] + h * (ep[1] + eps[1]),
                           j[2] + h * (ep[2] + eps[2]), j[3] + h * (ep[3] + eps[3]),
                           j[4] + h * (ep[4] + eps[4]), j[5] + h * (ep[5] + eps[5])]
        u = [(j[0] - t[0] * o[12]) / (1.0 + t[0] * g[12]),  # unrolled: a loop costs 1.7x
             (j[1] - t[1] * o[13]) / (1.0 + t[1] * g[13]),
             (j[2] - t[2] * o[14]) / (1.0 + t[2] * g[14]),
             (j[3] - t[3] * o[15]) / (1.0 + t[3] * g[15]),
             (j[4] - t[4] * o[16]) / (1.0 + t[4] * g[16]),
             (j[5] - t[5] * o[17]) / (1.0 + t[5] * g[17])]
        v = self._vals
        v[12:18] = u
        total = sum(v)
        if total - total != 0.0 and not all(map(math.isfinite, v)):  # as the bank's step
            raise ValueError(f"input must be finite, got {v}")
        self._in[:] = v
        self._pending = True  # into the memory at finish(); the output came from affine()
        self._e_prev = list(eps)
        self._n += 1
        return u


class Foritsm(CascadedSlidingMode):
    """FORITSM on x, y, z, φ, θ, ψ; gains in ``gains/foritsm.yaml``."""

    name: ClassVar[str] = "foritsm"
    AXIS_BOUNDS = _AXIS_BOUNDS
    TUNED = _TUNED

    def __init__(self, airframe: Airframe, gains: Mapping[str, Any], dt: float) -> None:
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
        # per channel: α, the core width of sig() and its slope eps^(α-1) (see sig())
        self._sig_par = [(a, e, e ** (a - 1.0) if e > 0 else 0.0)
                         for a, e in zip(self.alpha, self.eps, strict=True)]

    def _reset_operators(self) -> None:
        self._ops.reset()
        self._s_i = [0.0] * 6

    def finish_step(self) -> None:
        """This step's work that only the next step needs (:meth:`FractionalBank.finish`)."""
        self._ops.finish()

    def _integral(self, s: list[float], sat: list[int]) -> list[float]:
        """``Λ I^(1-β) S_I`` with ``S_I = I^β sig(S)^α`` (eqs. 17, 65-66; NOTES 1, 7).

        Anti-windup: an input that would push a saturated channel further
        (it enters U0 with a minus sign) is replaced by 0.
        """
        x = [0.0] * 6
        for i, (alpha, eps, slope) in enumerate(self._sig_par):
            si = s[i]  # sig(S)^α, inlined (see sig())
            a = abs(si)
            v = (math.copysign(a**alpha, si) if a >= eps else si * slope)
            x[i] = v if v * sat[i] >= 0.0 else 0.0
        s_i, j = self._ops.integrals_list(x)
        self._s_i = s_i
        lam = self.lam_
        return [lam[0] * j[0], lam[1] * j[1], lam[2] * j[2], lam[3] * j[3], lam[4] * j[4],
                lam[5] * j[5]]

    def _switching(self, sigma: list[float], sat: list[int]) -> list[float]:
        """``U1 = s^(λ-1)/(s^λ+T) ε``, ``ε = -((Υ_d+Υ_T+ζ_0) sign σ + K_f σ)`` (eqs. 22, 48)."""
        x = [0.0] * 6
        gs, kf = self.gain_sw, self.kf
        for i in range(6):
            si = sigma[i]
            v = -(gs[i] * (1.0 if si > 0.0 else (-1.0 if si < 0.0 else 0.0)) + kf[i] * si)
            x[i] = v if v * sat[i] <= 0.0 else 0.0
        return self._ops.filter_list(x)

    def _internals(self, e, de, s, sigma, u0, u1, u, sat) -> dict[str, float]:
        """The base names plus ``SI_x ... SI_psi`` (``S_I``), in one generated dict display."""
        return _internals_si(e, de, s, sigma, u0, u1, u, sat, self._s_i)


_internals_si = _gen_internals_dict((("SI", "s_i"),))
