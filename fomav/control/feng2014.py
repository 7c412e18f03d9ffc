"""Feng, Han, Yu 2014 chattering-free full-order sliding mode (the paper's ref. 12).

Theorem 1 of Labbadi et al. 2023 (eqs. 9-13) on the same six channels and
cascade as FORITSM (:class:`CascadedSlidingMode`): ``S`` of eq. (9) is the
surface of eqs. (57)-(62), ``U = G⁻¹(U0 + U1)`` with ``U0`` of eq. (12) plus
reference feedforward and drag cancellation, and the switching part

    U̇1 + T U1 = -(Υ_d + Υ_T + ζ_0) sign(S)                      (13)

discretised here on its own (not through the fractional filter): exact
integration of the lag with the input held over the step and sampled at its
end, ``U1_k = a U1_{k-1} + (1-a)/T ε_k``, ``a = exp(-T dt)``. FORITSM with
``Λ = 0, λ = 1, K_f = 0`` is this law (tests/test_foritsm.py compares them).
Part of the per-step core (mavshared.compiled).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import cython

from fomav.control.airframe import Airframe
from fomav.control.sliding import AXES, CascadedSlidingMode

_AXIS_BOUNDS: dict[str, tuple[float, float]] = {
    "kappa1": (0.0, 1e4),
    "kappa2": (0.0, 1e4),
    "mu": (0.05, 1.0),
    "sig_eps": (0.0, 10.0),
    "T": (0.0, 1e3),
    "Upsilon_d": (0.0, 1e3),
    "Upsilon_T": (0.0, 1e3),
    "zeta0": (0.0, 1e3),
}
_TUNED = ("kappa1", "kappa2", "mu", "T", "Upsilon_d")


class Feng2014(CascadedSlidingMode):
    """Full-order SMC of Feng et al. 2014; gains in ``gains/feng2014.yaml``."""

    name: ClassVar[str] = "feng2014"
    DEFERS_INTERNALS: ClassVar[bool] = True  # fomav.control.base.defers_internals
    AXIS_BOUNDS = _AXIS_BOUNDS
    TUNED = _TUNED

    def __init__(self, airframe: Airframe, gains: Mapping[str, Any], dt: float) -> None:
        ax = [gains["axes"][a] for a in AXES]
        t = [float(g["T"]) for g in ax]
        self._a = [math.exp(-ti * dt) for ti in t]
        self._b = [(1.0 - math.exp(-ti * dt)) / ti if ti > 0 else dt for ti in t]
        self.gain_sw = [float(g["Upsilon_d"]) + float(g["Upsilon_T"]) + float(g["zeta0"])
                        for g in ax]
        self._u1 = [0.0] * 6
        super().__init__(airframe, gains, dt)

    def _reset_operators(self) -> None:
        self._u1 = [0.0] * 6

    def _switching(self, sigma: list, sat: list) -> list:
        """Eq. (13) with σ = S; conditional integration when saturated (see base class)."""
        u1: list = self._u1
        a: list = self._a
        b: list = self._b
        gs: list = self.gain_sw
        i: cython.Py_ssize_t
        si: cython.double
        eps: cython.double
        d: cython.double
        ai: cython.double
        bi: cython.double
        ui: cython.double
        for i in range(6):
            si, eps, d = sigma[i], gs[i], sat[i]
            eps = -eps * (1.0 if si > 0.0 else (-1.0 if si < 0.0 else 0.0))  # -Υ sign(σ)
            if eps * d > 0.0:
                eps = 0.0
            ai, bi, ui = a[i], b[i], u1[i]
            u1[i] = ai * ui + bi * eps
        return list(u1)
