"""Lubich-type starting corrections for the online fractional operators.

Why: the L1 / L1-2 / product-trapezoid weights assume a signal that is smooth at
``t = 0``. Solutions of fractional equations (``D^a y = -a y`` -> ``y0 E_a(-a t^a)``)
and fractional integrals of smooth signals (``I^b f ~ t^b``) behave like
``t^sigma`` with non-integer ``sigma``, and the uniform-step schemes then make an
``O(dt^sigma)``-type error in the first steps that the memory carries along
(Stynes, O'Riordan & Gracia 2017; Lubich, Math. Comp. 45, 1985, and Diethelm, Ford &
Freed 2004 for correction weights).

Method (ours in the details): the corrected operator at step ``n`` is

    Q_corr u(t_n) = Q_h u(t_n) + sum_(j=1..q) V_(n,j) (u_j - u_0)

with weights that make it exact on ``t^sigma_r``, r = 1..q:
``sum_j V_(n,j) t_j^sigma_r = E_r(n)``, where ``E_r(n) = Q t^sigma_r (t_n) -
Q_h t^sigma_r (t_n)`` is the scheme's own error on that power (closed form minus the
same SOE recursion run on the power). Equivalently, once ``q`` samples are in, the
first samples are fitted by ``u_0 + sum_r c_r t^sigma_r`` and the output is corrected
by ``sum_r c_r E_r(n)``: O(q) work per step and channel.

``E_r(n)`` does not depend on the signal, only on the operator, its order, ``dt``,
the scheme and the kernel, so it is tabulated once (``N_TABLE`` steps, cached) and
beyond the table continued by its measured power tail ``E_r(n) ~ C_r n^p``
(``p = -1 - a`` for a Caputo derivative of order a, ``p = v - 1`` for an integral of
order v: the early error seen through the kernel's tail).

Exponents: the ``m`` smallest non-integer values of ``j + k gamma`` (j, k >= 0), then
1, so ``q = m + 1``. The schemes are exact on ``t`` (``E = 0``); keeping 1 in the set
keeps the corrected scheme exact on linear data from step ``q`` on.
Causality: at step ``n < q`` only the first ``n`` exponents are used, singular ones
first: asking for corrections asserts that the input starts like ``t^gamma``, so the
first difference is read as that power (on smooth data this is a transient output
error in steps 1..q-1 only; corrections never enter the SOE state). A solver of
``D^a y = f(y)`` can instead take the first ``q`` samples together from
``start_system()`` (all ``q`` powers, as in Lubich's and Diethelm's starting
procedures); the operator's state after step ``q`` is the same either way.
"""

from __future__ import annotations

import math

import numpy as np

N_TABLE = 2000
MAX_CORRECTIONS = 4


def check_corrections(corrections: int) -> int:
    """``corrections`` as an int in [0, MAX_CORRECTIONS], or ValueError."""
    if isinstance(corrections, bool) or not isinstance(corrections, int | np.integer):
        raise ValueError(f"corrections must be an integer, got {corrections!r}")
    if not 0 <= corrections <= MAX_CORRECTIONS:
        raise ValueError(f"corrections must be in 0..{MAX_CORRECTIONS}, got {corrections!r}")
    return int(corrections)


def singular_exponents(gamma: float, m: int, bound: float) -> tuple[float, ...]:
    """The ``m`` smallest non-integer ``j + k gamma`` (j, k >= 0), then 1.0.

    ``bound`` is the scheme's order: a power ``t^sigma`` with ``sigma >= bound`` is
    resolved by the scheme itself, and its table error grows with ``t`` (measured: such
    a correction makes the late error worse), so asking for it is a ValueError."""
    if not (math.isfinite(gamma) and 0.0 < gamma <= 2.0):
        raise ValueError(f"exponent must be in (0, 2], got {gamma!r}")
    found: list[float] = []
    for j in range(m + 2):
        for k in range(1, int(math.ceil((m + 2) / gamma)) + 1):
            s = j + k * gamma
            if abs(s - round(s)) > 1e-9 and all(abs(s - f) > 1e-9 for f in found):
                found.append(s)
    if len(found) < m:
        raise ValueError(
            f"exponent={gamma!r} gives only integer powers j + k*exponent; "
            "starting corrections need a non-integer exponent (give exponent=...)"
        )
    exps = sorted(found)[:m]
    if exps[-1] >= bound - 1e-9:
        ok = sum(e < bound - 1e-9 for e in exps)
        raise ValueError(
            f"corrections={m} needs the power t^{exps[-1]:g}, not below the scheme's order "
            f"{bound:g}; use corrections <= {ok} for exponent={gamma:g}"
        )
    return (*exps, 1.0)


class StartCorrection:
    """Per-channel starting-correction state for one operator bank.

    ``exps`` (channels, q) are the exponents, ``table`` (N + 1, channels, q) the
    scheme's error ``E_r(n)`` on ``t^exps``, ``tail`` (channels,) the power ``p``
    of ``E_r(n) ~ C n^p`` beyond the table.
    """

    def __init__(self, exps: np.ndarray, table: np.ndarray, tail: np.ndarray, dt: float) -> None:
        channels, q = exps.shape
        self.q = q
        self._table = table
        self._n_tab = table.shape[0] - 1
        self._tail = tail
        # V rows for the first q steps (n uses the first n exponents), and the
        # inverse transposed fit matrix for the coefficients c once q samples are in.
        self._v = np.zeros((q + 1, channels, q))
        self.v_full = np.zeros((q + 1, channels, q))  # non-causal weights (start_system)
        self._fit = np.zeros((channels, q, q))
        for c in range(channels):
            a_mat = (np.arange(1, q + 1)[None, :] * dt) ** exps[c][:, None]  # [r, j]
            for n in range(1, q + 1):
                self._v[n, c, :n] = np.linalg.solve(a_mat[:n, :n], table[n, c, :n])
                self.v_full[n, c] = np.linalg.solve(a_mat, table[n, c])
            self._fit[c] = np.linalg.inv(a_mat.T)
        self._du = np.zeros((channels, q))
        self._coef = np.zeros((channels, q))
        self.u0 = np.zeros(channels)
        self._c_tail = np.zeros(channels)
        self._zero = np.zeros(channels)

    def reset(self) -> None:
        self._du.fill(0.0)
        self._coef.fill(0.0)
        self.u0.fill(0.0)
        self._c_tail.fill(0.0)

    def affine(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(gain, offset)``: the correction at step ``n`` is ``gain * x + offset``."""
        if n == 0:
            return self._zero, self._zero
        if n <= self.q:
            v = self._v[n]
            gain = v[:, n - 1]
            offset = (v[:, : n - 1] * self._du[:, : n - 1]).sum(axis=1) - gain * self.u0
            return gain, offset
        if n <= self._n_tab:
            return self._zero, (self._coef * self._table[n]).sum(axis=1)
        return self._zero, self._c_tail * (n / self._n_tab) ** self._tail

    def record(self, n: int, x: np.ndarray) -> None:
        """Store the sample taken at step ``n`` (only the first ``q + 1`` matter)."""
        if n == 0:
            self.u0[:] = x
        elif n <= self.q:
            self._du[:, n - 1] = x - self.u0
            if n == self.q:
                self._coef[:] = np.einsum("cjr,cr->cj", self._fit, self._du)
                self._c_tail[:] = (self._coef * self._table[self._n_tab]).sum(axis=1)
