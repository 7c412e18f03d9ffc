"""Online fractional operators with O(1) work and memory per step (SOE history).

All three operators sample their input on a uniform grid ``t_n = n dt`` (the first
``step`` is ``t = 0``) and split the memory integral at ``t_(n-1)``:

* the *local* part over ``[t_(n-1), t_n]`` is integrated exactly with the exact
  power kernel;
* the *history* part over ``[0, t_(n-1)]`` uses the SOE kernel of ``soe.py``
  (arguments ``t_n - s >= dt``), so it is a sum of exponentially weighted states,
  each advanced by one exact recurrence per step.

Formulas (``z_j = s_j dt``, ``phi1(z) = (1-e^-z)/z``, ``psi(z) = (1-e^-z(1+z))/z^2``):

Caputo, fast L1 (Jiang et al. 2017), ``u`` piecewise linear::

    D^a u(t_n) ~ (u_n - u_(n-1)) dt^-a / Gamma(2-a) + sum_j w_j H_j(n) / Gamma(1-a)
    H_j(n+1) = e^-z_j H_j(n) + (u_n - u_(n-1)) e^-z_j phi1(z_j),   H_j(1) = 0

Caputo, fast L1-2 (``scheme="l1-2"``; Gao, Sun & Zhang, J. Comput. Phys. 259, 2014):
on every interval but the first, ``u`` is the quadratic through the last three
samples, so with ``d_n = u_n - u_(n-1)`` and ``dd_n = d_n - d_(n-1)`` (n >= 2)::

    local  = dt^-a / Gamma(2-a) (d_n + dd_n a / (2 (2-a)))
    H_j(n+1) = e^-z_j H_j(n) + e^-z_j (d_n phi1(z_j) + dd_n (phi1(z_j)/2 - psi(z_j)))

Riemann-Liouville integral, product trapezoid, ``f`` piecewise linear::

    I^v f(t_n) ~ dt^v/Gamma(v+2) (v f_(n-1) + f_n) + sum_j w_j H_j(n) / Gamma(v)
    H_j(n+1) = e^-z_j H_j(n) + dt e^-z_j (psi f_(n-1) + (phi1 - psi) f_n)

with kernel ``t^(v-1)``; for ``v = 1`` the kernel is exactly one term (s = 0, w = 1)
and the scheme is the plain trapezoid rule. The integral's per-step history update
and the derivative's step run as numpy array operations, or compiled (the per-step
core, mavshared.compiled) as C loops over the same arrays in the same order
(:class:`_IntegralHistory`, :class:`_CaputoHistory`).

Fractional filter (paper eq. 22/27/48), ``D^l U + T U = D^(l-1) e``, zero initial
state. Applying ``I^l`` gives the second-kind Volterra equation
``U + T I^l U = I^1 e``, solved implicitly each step with the product trapezoid
above (``I^1 e`` by the trapezoid rule). For ``l = 1`` this is exactly the Tustin
(trapezoidal) discretisation of ``U' + T U = e``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from functools import lru_cache

import cython
import numpy as np
from cython.cimports.libc.math import fabs, isfinite

from .correction import N_TABLE, StartCorrection, check_corrections, singular_exponents
from .soe import soe_kernel

DEFAULT_TOL = 1e-9
DEFAULT_T_MAX = 1e4
# History states of a quiet input decay geometrically; float64 arithmetic on subnormal
# numbers (< 2.2e-308) is ~100x slower, so tiny states are zeroed every few steps.
_FLUSH_EVERY = 64
_TINY = 1e-200
# OpenBLAS's dgemv_t works on row blocks of this many rows (see _advance_rows)
_BLAS_NBMAX = 2048


def _flush_tiny(state: np.ndarray) -> None:
    """Zero states below 1e-200 in magnitude (no effect on accuracy, avoids subnormals)."""
    state[np.abs(state) < _TINY] = 0.0


def _phi1_psi(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``phi1(z) = int_0^1 e^(-z v) dv`` and ``psi(z) = int_0^1 v e^(-z v) dv``, stable at 0."""
    z = np.asarray(z, dtype=float)
    small = z < 0.1
    zs = np.where(small, 0.0, z)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi1 = np.where(small, 0.0, -np.expm1(-zs) / zs)
        psi = np.where(small, 0.0, (1.0 - np.exp(-zs) * (1.0 + zs)) / zs**2)
    zz = np.where(small, z, 0.0)
    term = np.ones_like(zz)
    ser_phi = np.zeros_like(zz)
    ser_psi = np.zeros_like(zz)
    for k in range(18):  # sum (-z)^k / k! * (1/(k+1), 1/(k+2))
        ser_phi += term / (k + 1)
        ser_psi += term / (k + 2)
        term = term * (-zz) / (k + 1)
    return np.where(small, ser_phi, phi1), np.where(small, ser_psi, psi)


@cython.annotation_typing(False)  # Python's types: user input is checked
def _per_channel(name: str, value: float | Sequence[float], channels: int) -> np.ndarray:
    """Broadcast a scalar or per-channel sequence to shape (channels,), or ValueError."""
    if isinstance(channels, bool) or not isinstance(channels, int | np.integer) or channels < 1:
        raise ValueError(f"channels must be a positive integer, got {channels!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        msg = f"{name} must be a number or a sequence of numbers, got {value!r}"
        raise ValueError(msg) from None
    if arr.ndim == 0:
        arr = np.full(channels, float(arr))
    elif arr.shape != (channels,):
        raise ValueError(
            f"{name} has shape {arr.shape} but channels={channels}: "
            f"give one value or exactly {channels} values"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _check_range(name: str, arr: np.ndarray, lo: float, hi: float, hi_closed: bool) -> None:
    bad = (arr <= lo) | ((arr > hi) if hi_closed else (arr >= hi))
    if np.any(bad):
        interval = f"({lo:g}, {hi:g}{']' if hi_closed else ')'}"
        raise ValueError(f"{name} must be in {interval}, got {arr[bad][0]:g}")


@cython.annotation_typing(False)  # Python's types: user input is checked
def _check_dt(dt: float, t_max: float, tol: float) -> tuple[float, float, float]:
    for name, v in (("dt", dt), ("t_max", t_max), ("tol", tol)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    if t_max <= dt:
        raise ValueError(f"t_max must exceed dt, got t_max={t_max!r} <= dt={dt!r}")
    if tol >= 1e-2:
        raise ValueError(f"tol must be < 1e-2, got {tol!r}")
    return float(dt), float(t_max), float(tol)


def _soe_bank(betas: np.ndarray, dt: float, t_max: float, tol: float):
    """Per-channel SOE rates and weights, padded to a common length with inert terms."""
    kernels = [soe_kernel(float(b), dt, t_max, tol) for b in betas]
    k_max = max(len(s) for s, _ in kernels)
    rates = np.full((len(betas), k_max), 1e3 / dt)  # padding: e^-z = 0, weight 0
    weights = np.zeros((len(betas), k_max))
    for c, (s, w) in enumerate(kernels):
        rates[c, : len(s)] = s
        weights[c, : len(w)] = w
    return rates, weights


@lru_cache(maxsize=32)
def _start_table(kind: str, orders: tuple, exps: tuple, dt: float, tol: float, t_max: float,
                 scheme: str) -> np.ndarray:
    """``E_r(n)`` (N_TABLE + 1, channels, q): closed form minus the uncorrected operator
    on ``t^sigma_r``, run as one hidden bank (signal-independent, so computed once)."""
    sig = np.array(exps)  # (channels, q)
    ch, q = sig.shape
    order = np.repeat(np.array(orders), q)
    flat = sig.ravel()
    if kind == "caputo":
        op: CaputoDerivative | FractionalIntegral = CaputoDerivative(
            order, dt, ch * q, tol=tol, t_max=t_max, scheme=scheme
        )
        shift = -order
    else:
        op = FractionalIntegral(order, dt, ch * q, tol=tol, t_max=t_max)
        shift = order
    # closed form: Q t^s = Gamma(s + 1) / Gamma(s + 1 + shift) t^(s + shift)
    coef = np.array([math.gamma(s + 1) / math.gamma(s + 1 + k) for s, k in zip(flat, shift,
                                                                               strict=True)])
    table = np.zeros((N_TABLE + 1, ch * q))
    for n in range(N_TABLE + 1):
        t = n * dt
        y = op.step(t**flat)
        if n:
            table[n] = coef * t ** (flat + shift) - y
    table = table.reshape(N_TABLE + 1, ch, q)
    table.setflags(write=False)  # shared through the cache
    return table


@cython.annotation_typing(False)  # Python's types: user input is checked
def _start_correction(kind: str, orders: np.ndarray, corrections: int,
                      exponent: float | Sequence[float] | None, dt: float, tol: float,
                      t_max: float, scheme: str = "") -> StartCorrection | None:
    """The operator's starting correction, or None for ``corrections == 0`` (old scheme)."""
    m = check_corrections(corrections)
    if m == 0:
        return None
    gammas = orders if exponent is None else _per_channel("exponent", exponent, len(orders))
    if kind == "caputo":
        bounds = (3.0 if scheme == "l1-2" else 2.0) - orders  # the scheme's order
    else:
        bounds = np.full(len(orders), 2.0)  # product trapezoid
    exps = tuple(
        singular_exponents(float(g), m, float(b)) for g, b in zip(gammas, bounds, strict=True)
    )
    table = _start_table(kind, tuple(orders.tolist()), exps, dt, tol, t_max, scheme)
    tail = -1.0 - orders if kind == "caputo" else orders - 1.0
    return StartCorrection(np.array(exps), table, tail, dt)


def _finite(a: np.ndarray) -> bool:
    """Every value of the 1-d float array ``a`` finite (a C loop when compiled)."""
    if cython.compiled:
        return _all_finite(a)
    return bool(np.isfinite(a).all())


@cython.cfunc
@cython.boundscheck(False)
@cython.wraparound(False)
def _all_finite(a: cython.double[:]) -> cython.bint:
    i: cython.Py_ssize_t
    for i in range(a.shape[0]):
        if not isfinite(a[i]):
            return False
    return True


class _Operator:
    """Shared input handling: scalar <-> float, array <-> (channels,) ndarray."""

    channels: int
    _n: int

    def _input(self, x: float | Sequence[float] | np.ndarray) -> tuple[np.ndarray, bool]:
        a = np.asarray(x, dtype=float)
        if a.ndim == 0:
            if self.channels != 1:
                raise ValueError(f"expected {self.channels} input values, got a scalar")
            a = a.reshape(1)
            scalar = True
        elif a.shape != (self.channels,):
            raise ValueError(f"expected input of shape ({self.channels},), got shape {a.shape}")
        else:
            scalar = False
        if not _finite(a):
            raise ValueError(f"input must be finite, got {a.tolist()}")
        return a, scalar

    @staticmethod
    def _output(y: np.ndarray, scalar: bool) -> float | np.ndarray:
        return float(y[0]) if scalar else y.copy()

    _corr: StartCorrection | None

    def start_system(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G, h)``: the outputs at steps 1..q with all ``q`` starting corrections are
        ``G @ [u_1..u_q] + h`` (per channel: G (channels, q, q), h (channels, q); no channel
        axis when ``channels == 1``). Call right after the first sample (t = 0).

        Why: at steps n < q a causal correction cannot tell the powers apart; a solver of
        ``D^a y = f(y)`` solves for the first q samples together (Lubich's starting values),
        then feeds them with ``step`` (the state after step q does not depend on which
        weights gave the early outputs) and goes on with ``affine()``.
        """
        corr = self._corr
        if corr is None:
            raise ValueError("start_system() needs corrections > 0")
        if self._n != 1:
            raise ValueError(f"start_system() must follow the first sample; {self._n} taken")
        q, u0 = corr.q, corr.u0.copy()
        base = copy.deepcopy(self)
        base._corr = None

        def outputs(k: int) -> np.ndarray:  # (q, channels) for samples u0 + delta_k
            op = copy.deepcopy(base)
            return np.array([op._step_array(u0 + (j == k)).copy() for j in range(1, q + 1)])

        b0 = outputs(0)
        g = np.stack([outputs(k) - b0 for k in range(1, q + 1)], axis=-1)  # (q, ch, q)
        g += corr.v_full[1:]
        g = g.transpose(1, 0, 2)  # (channels, n, j)
        h = b0.T - g.sum(axis=2) * u0[:, None]
        return (g[0], h[0]) if self.channels == 1 else (g, h)

    @property
    def steps(self) -> int:
        """Number of samples taken since construction or ``reset()``."""
        return self._n


class _SoeOperator(_Operator):
    """History buffers, reset and step shared by the two SOE operators (Caputo, integral)."""

    order: np.ndarray
    dt: float
    tol: float
    t_max: float

    @cython.annotation_typing(False)  # corrections is checked here: Python's types
    def _start_history(self, rates: np.ndarray, weights: np.ndarray, kind: str,
                       corrections: int, exponent: float | Sequence[float] | None,
                       scheme: str = "") -> None:
        """Zeroed SOE states for ``rates``/``weights`` (channels, K) and the start correction."""
        self.n_exp = int((weights > 0).sum(axis=1).max())
        self._state = np.zeros_like(rates)
        self._ones = np.ones(rates.shape[1])
        self._tmp = np.zeros_like(rates)
        self._hist = np.zeros(self.channels)
        self._prev = np.zeros(self.channels)
        self._out = np.zeros(self.channels)
        self._n = 0
        self.corrections = check_corrections(corrections)
        self._corr = _start_correction(
            kind, self.order, corrections, exponent, self.dt, self.tol, self.t_max, scheme
        )
        # The compiled history update (_history), built on first use. Only where np.dot goes
        # to OpenBLAS's dgemv_t, whose order _advance_rows reproduces, or for one channel to
        # a ddot whose order _ddot_sum reproduces (checked here on this K): not for one SOE
        # term (numpy takes a scalar product there), nor beyond the first row block.
        ch, k = self._state.shape
        self._kernel_ok = (cython.compiled and 2 <= k < _BLAS_NBMAX
                           and (ch >= 2 or _ddot_order_holds(k)))
        self._kernel = None

    def __getstate__(self) -> dict:
        """Copies and pickles leave the compiled kernel behind (it views this object's arrays)."""
        state = self.__dict__.copy()
        state["_kernel"] = None
        return state

    def reset(self) -> None:
        """Forget all history (the next ``step`` is t = 0 again)."""
        self._state.fill(0.0)
        self._hist.fill(0.0)
        self._prev.fill(0.0)
        self._n = 0
        if self._corr is not None:
            self._corr.reset()

    def step(self, x: float | Sequence[float] | np.ndarray) -> float | np.ndarray:
        """Take the input at ``t_n``, return the operator's output at ``t_n`` (class doc)."""
        u, scalar = self._input(x)
        return self._output(self._step_array(u), scalar)


class CaputoDerivative(_SoeOperator):
    """Caputo derivative ``D^order`` of a sampled signal, order in (0, 1), SOE history.

    ``scheme="l1-2"`` (default): quadratic interpolation (order 3 - a on smooth signals),
    needed to meet 1e-4 on ``D^a sin t`` at 250 Hz for a near 1; ``scheme="l1"``: the
    plain fast L1 scheme (order 2 - a, one fewer K-wide update per step).

    ``step(x)`` takes ``u(t_n)`` and returns ``D^order u(t_n)`` (0 at ``t = 0``).
    History is exact up to the kernel tolerance ``tol`` for lags in ``[dt, t_max]``;
    for lags beyond ``t_max`` the kernel decays faster than ``t^-order`` (very old
    history is gradually forgotten; see docs/fractional.md).
    """

    @cython.annotation_typing(False)  # Python's types: user input is checked
    def __init__(
        self,
        order: float | Sequence[float],
        dt: float,
        channels: int = 1,
        *,
        tol: float = DEFAULT_TOL,
        t_max: float = DEFAULT_T_MAX,
        scheme: str = "l1-2",
        corrections: int = 0,
        exponent: float | Sequence[float] | None = None,
    ) -> None:
        self.order = _per_channel("order", order, channels)
        _check_range("order", self.order, 0.0, 1.0, hi_closed=False)
        self.dt, self.t_max, self.tol = _check_dt(dt, t_max, tol)
        if scheme not in ("l1", "l1-2"):
            raise ValueError(f"scheme must be 'l1' or 'l1-2', got {scheme!r}")
        self.scheme = scheme
        self.channels = channels
        a = self.order
        rates, weights = _soe_bank(a, self.dt, self.t_max, self.tol)
        z = rates * self.dt
        phi1, psi = _phi1_psi(z)
        self._decay = np.exp(-z)
        w = weights / np.array([math.gamma(1.0 - v) for v in a])[:, None]
        self._g_d = w * self._decay * phi1  # folded w_j/Gamma(1-a) e^-z phi1: weight of d_n
        self._g_dd = w * self._decay * (0.5 * phi1 - psi)  # L1-2: weight of dd_n
        self._gain_l1 = np.array([self.dt**-v / math.gamma(2.0 - v) for v in a])
        self._q = a / (2.0 * (2.0 - a)) if scheme == "l1-2" else np.zeros(channels)
        self._d_prev = np.zeros(channels)
        self._du = np.zeros(channels)
        self._dd = np.zeros(channels)
        self._start_history(rates, weights, "caputo", corrections, exponent, scheme)

    def _history(self) -> _CaputoHistory | None:
        """The compiled step on this object's arrays; None when interpreted."""
        if self._kernel is None and self._kernel_ok and cython.compiled:
            self._kernel = _CaputoHistory(self)
        return self._kernel

    def reset(self) -> None:
        """Forget all history (the next ``step`` is t = 0 again)."""
        super().reset()
        self._d_prev.fill(0.0)

    def _l12(self) -> bool:
        """True when the next step uses the quadratic (L1-2) local interval."""
        return self.scheme == "l1-2" and self._n >= 2

    def affine(self) -> tuple[float | np.ndarray, float | np.ndarray]:
        """``(gain, offset)`` such that the next ``step(x)`` returns ``gain * x + offset``.

        Why: lets a caller solve implicit equations such as ``D^a y = f(y)`` exactly
        in the newest sample without a trial step.
        """
        if self.channels == 1 and self._n > 0 and self._corr is None:
            kern = self._history()
            if kern is not None:
                return kern.affine1(self._n)
        if self._n == 0:
            gain = np.zeros(self.channels)
            offset = np.zeros(self.channels)
        elif self._l12():
            # local = g ((1+q) d_n - q d_(n-1)),  d_n = x - prev
            gain = self._gain_l1 * (1.0 + self._q)
            offset = self._hist - gain * self._prev - self._gain_l1 * self._q * self._d_prev
        else:
            gain = self._gain_l1.copy()
            offset = self._hist - self._gain_l1 * self._prev
        if self._corr is not None:
            g_c, o_c = self._corr.affine(self._n)
            gain = gain + g_c
            offset = offset + o_c
        if self.channels == 1:
            return float(gain[0]), float(offset[0])
        return gain, offset

    def _step_array(self, u: np.ndarray) -> np.ndarray:
        """Core step on a validated (channels,) array; returns the internal output buffer."""
        out = self._out
        kern = self._history() if self._n > 0 else None
        if self._n == 0:
            out.fill(0.0)  # Caputo derivative of a signal with finite slope is 0 at t = 0
        elif kern is not None:
            kern.step(u, self._n)
        else:
            du = np.subtract(u, self._prev, out=self._du)
            np.multiply(self._gain_l1, du, out=out)
            st = self._state
            np.multiply(st, self._decay, out=st)  # advance the history to t_(n+1)
            np.multiply(self._g_d, du[:, None], out=self._tmp)
            st += self._tmp
            if self._l12():
                dd = np.subtract(du, self._d_prev, out=self._dd)
                out += self._gain_l1 * self._q * dd
                np.multiply(self._g_dd, dd[:, None], out=self._tmp)
                st += self._tmp
            out += self._hist
            np.dot(st, self._ones, out=self._hist)  # [t_(n-1), t_n] has joined the history
            if self._n % _FLUSH_EVERY == 0:
                _flush_tiny(st)
            self._d_prev[:] = du
        if self._corr is not None:
            g_c, o_c = self._corr.affine(self._n)
            out += g_c * u + o_c
            self._corr.record(self._n, u)
        self._prev[:] = u
        self._n += 1
        return out


@cython.cfunc
@cython.boundscheck(False)
@cython.wraparound(False)
@cython.initializedcheck(False)
def _flush_rows(st: cython.double[:, ::1]) -> cython.void:
    """:func:`_flush_tiny` as a C loop."""
    c: cython.Py_ssize_t
    j: cython.Py_ssize_t
    for c in range(st.shape[0]):
        for j in range(st.shape[1]):
            if fabs(st[c, j]) < _TINY:
                st[c, j] = 0.0


@cython.final
@cython.cclass
class _CaputoHistory:
    """:class:`CaputoDerivative`'s step (``n > 0``) as C loops over its own arrays.

    The numpy form's operations in its order: the local part, then the history
    update and its row sums by :func:`_advance_rows` (np.dot's order), so results
    are bit-identical. A step without the L1-2 term (the plain L1 scheme, and L1-2's
    first step) passes ``decay · (-0.0)`` as the third term: adding -0.0 is exact
    for every double (``decay >= 0``), so the update is numpy's two terms.
    Built only when compiled.
    """

    state: cython.double[:, ::1]
    decay: cython.double[:, ::1]
    g_d: cython.double[:, ::1]
    g_dd: cython.double[:, ::1]
    prev: cython.double[::1]
    hist: cython.double[::1]
    out: cython.double[::1]
    du: cython.double[::1]
    dd: cython.double[::1]
    d_prev: cython.double[::1]
    minus_zero: cython.double[::1]
    gain: cython.double[::1]
    q: cython.double[::1]
    gain_q: cython.double[::1]
    l12: cython.bint

    def __init__(self, op) -> None:  # a CaputoDerivative (defined below)
        self.state, self.decay = op._state, op._decay
        self.g_d, self.g_dd = op._g_d, op._g_dd
        self.prev, self.hist, self.out = op._prev, op._hist, op._out
        self.du, self.dd, self.d_prev = op._du, op._dd, op._d_prev
        self.minus_zero = np.full(op.channels, -0.0)
        self.gain, self.q = op._gain_l1, op._q
        self.gain_q = op._gain_l1 * op._q  # the numpy form's (gain_l1 * q) * dd, rounded alike
        self.l12 = op.scheme == "l1-2"

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    @cython.initializedcheck(False)
    def step(self, u: cython.double[:], n: cython.long) -> None:
        """``out`` = the derivative at step ``n`` of the finite samples ``u``; the memory
        advanced (``prev`` is the caller's to update, after its corrections)."""
        du: cython.double[::1] = self.du
        dd: cython.double[::1] = self.dd
        out: cython.double[::1] = self.out
        three: cython.bint = self.l12 and n >= 2
        c: cython.Py_ssize_t
        for c in range(du.shape[0]):
            du[c] = u[c] - self.prev[c]
            out[c] = self.gain[c] * du[c]
            if three:
                dd[c] = du[c] - self.d_prev[c]
                out[c] = out[c] + self.gain_q[c] * dd[c]
            out[c] = out[c] + self.hist[c]
        if three:
            _advance_rows(self.state, self.decay, self.g_d, self.g_dd, du, dd, self.hist)
        else:
            _advance_rows(self.state, self.decay, self.g_d, self.decay, du, self.minus_zero,
                          self.hist)
        if n % _FLUSH_EVERY == 0:
            _flush_rows(self.state)
        for c in range(du.shape[0]):
            self.d_prev[c] = du[c]

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    @cython.initializedcheck(False)
    def affine1(self, n: cython.long) -> tuple:
        """:meth:`CaputoDerivative.affine` of one channel at step ``n > 0`` (no starting
        correction), the numpy form's operations in its order."""
        gain: cython.double
        if self.l12 and n >= 2:
            gain = self.gain[0] * (1.0 + self.q[0])
            return gain, (self.hist[0] - gain * self.prev[0]) - self.gain_q[0] * self.d_prev[0]
        return self.gain[0], self.hist[0] - self.gain[0] * self.prev[0]


@cython.final
@cython.cclass
class _IntegralHistory:
    """:class:`FractionalIntegral`'s per-step update as C loops over its own arrays.

    The same operations in the same order as the numpy form of
    :meth:`FractionalIntegral._advance` and :meth:`FractionalIntegral.affine`
    (elementwise products and sums are exactly rounded either way; no fused
    multiply-add in the build), and the row sums in the order numpy's ``np.dot``
    gets from OpenBLAS (:func:`_advance_rows`), so results are bit-identical.
    Built only when compiled: interpreted, numpy is the faster form.
    """

    state: cython.double[:, ::1]
    decay: cython.double[:, ::1]
    g_prev: cython.double[:, ::1]
    g_new: cython.double[:, ::1]
    prev: cython.double[::1]
    hist: cython.double[::1]
    c_prev: cython.double[::1]
    c_new: cython.double[::1]

    def __init__(self, op) -> None:  # a FractionalIntegral (defined below)
        self.state, self.decay = op._state, op._decay
        self.g_prev, self.g_new = op._g_prev, op._g_new
        self.prev, self.hist = op._prev, op._hist
        self.c_prev, self.c_new = op._c_prev, op._c_new

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    @cython.initializedcheck(False)
    def take(self, f: cython.double[:], n: cython.long) -> None:
        """Sample ``f`` (``channels`` finite values) at step ``n`` into the memory."""
        st: cython.double[:, ::1] = self.state
        prev: cython.double[::1] = self.prev
        c: cython.Py_ssize_t
        if n > 0:
            # st = st*decay + g_prev prev + g_new f, summed into hist in the same pass
            _advance_rows(st, self.decay, self.g_prev, self.g_new, prev, f, self.hist)
            if n % _FLUSH_EVERY == 0:
                _flush_rows(st)
        for c in range(prev.shape[0]):
            prev[c] = f[c]

    @cython.cfunc
    @cython.boundscheck(False)
    @cython.wraparound(False)
    @cython.initializedcheck(False)
    def take_affine(self, f: cython.double[::1], n: cython.long, gain: cython.double[::1],
                    offset: cython.double[::1]) -> cython.void:
        """:meth:`take` then :meth:`affine` (the step after ``n``): one C call a step."""
        self.take(f, n)
        self.affine(gain, offset)

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    @cython.initializedcheck(False)
    def take_vector(self, x: object, n: cython.long) -> cython.bint:
        """:meth:`take` ``x`` if it is a contiguous float64 vector of ``channels`` finite
        values (True); anything else is left to the caller's checks (False)."""
        f: cython.double[::1]
        try:
            f = x
        except (TypeError, ValueError, BufferError):
            return False
        if f.shape[0] != self.prev.shape[0] or not _all_finite(f):
            return False
        self.take(f, n)
        return True

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    @cython.initializedcheck(False)
    def affine(self, gain: cython.double[:], offset: cython.double[:]) -> None:
        """``gain = c_new``, ``offset = c_prev·prev + hist`` (no starting correction, n > 0)."""
        c_new: cython.double[::1] = self.c_new
        c_prev: cython.double[::1] = self.c_prev
        prev: cython.double[::1] = self.prev
        hist: cython.double[::1] = self.hist
        c: cython.Py_ssize_t
        for c in range(prev.shape[0]):
            gain[c] = c_new[c]
            offset[c] = c_prev[c] * prev[c] + hist[c]


@cython.cfunc
def _ddot_sum(x: cython.p_double, n: cython.Py_ssize_t) -> cython.double:
    """``x[0] + ... + x[n-1]`` in the order of ``np.dot`` of a one-row matrix and ones:
    OpenBLAS's ``ddot`` with its SkylakeX micro-kernel (kernel/x86_64/ddot.c and
    ddot_microk_skylakex-2.c, which it runs where AVX-512 is): the first ``n & -16``
    terms through four accumulators of eight lanes (blocks of 32), each folded to
    four, then four of four lanes (blocks of 16); per lane ``((a0 + a1) + a2) + a3``,
    the lanes ``(l0 + l2) + (l1 + l3)``; the rest added left to right. Another
    kernel sums in another order: :func:`_ddot_order_holds` checks before use."""
    n16: cython.Py_ssize_t = n & -16
    n32: cython.Py_ssize_t = n16 & -32
    a = cython.declare(cython.double[4][4])  # compiled only (C arrays)
    z = cython.declare(cython.double[8][4])  # C double z[4][8]: the sizes read inside out
    i: cython.Py_ssize_t = 0
    m: cython.Py_ssize_t
    lane: cython.Py_ssize_t
    for m in range(4):
        for lane in range(4):
            a[m][lane] = 0.0
    if n32:
        for m in range(4):
            for lane in range(8):
                z[m][lane] = 0.0
        while i < n32:
            for m in range(4):
                for lane in range(8):
                    z[m][lane] += x[i + 8 * m + lane]
            i += 32
        for m in range(4):
            for lane in range(4):
                a[m][lane] = z[m][lane] + z[m][lane + 4]
    while i < n16:
        for m in range(4):
            for lane in range(4):
                a[m][lane] += x[i + 4 * m + lane]
        i += 16
    for lane in range(4):
        a[0][lane] = ((a[0][lane] + a[1][lane]) + a[2][lane]) + a[3][lane]
    dot: cython.double = (a[0][0] + a[0][2]) + (a[0][1] + a[0][3])
    while i < n:
        dot += x[i]
        i += 1
    return dot


_DDOT_ORDER: dict[int, bool] = {}  # K -> whether _ddot_sum is np.dot's order here


def _ddot_order_holds(k: int) -> bool:
    """True when this machine's ``np.dot`` of a (1, K) matrix and ones sums in
    :func:`_ddot_sum`'s order, on 64 rows of wide-ranging values (sums in another
    order differ on most of them)."""
    if k not in _DDOT_ORDER:
        rng = np.random.default_rng(k)
        rows = rng.normal(size=(64, k)) * 10.0 ** rng.uniform(-6, 6, size=(64, k))
        ones, out = np.ones(k), np.empty(1)
        same = True
        for row in rows:
            np.dot(row[None, :], ones, out=out)
            same = same and _row_sum(row) == out[0]
        _DDOT_ORDER[k] = same
    return _DDOT_ORDER[k]


@cython.boundscheck(False)
@cython.wraparound(False)
def _row_sum(row: cython.double[::1]) -> float:
    """:func:`_ddot_sum` of a contiguous row (for the check)."""
    return _ddot_sum(cython.address(row[0]), row.shape[0])


@cython.cfunc
@cython.boundscheck(False)
@cython.wraparound(False)
@cython.initializedcheck(False)
def _advance_rows(st: cython.double[:, ::1], decay: cython.double[:, ::1],
                  g_prev: cython.double[:, ::1], g_new: cython.double[:, ::1],
                  prev: cython.double[::1], f: cython.double[:],
                  out: cython.double[::1]) -> cython.void:
    """``st = (st·decay + g_prev·prev) + g_new·f`` per term, then ``out = st @ ones``.

    The row sums come in the order of numpy's ``np.dot`` with OpenBLAS, taken in
    the same pass as the update (each new term is added to its lane as it is
    stored). numpy hands a C-ordered (channels, K) matrix times a vector to
    OpenBLAS's ``dgemv_t`` (kernel/x86_64/dgemv_t_4.c with the Haswell
    micro-kernel, which OpenBLAS runs on Haswell, Zen and SkylakeX cores): terms
    ``j < K - K % 4`` go through vector kernels, channels four at a time (four
    lanes per channel ``j % 4``, added ``(l0 + l2) + (l1 + l3)``), then a pair of
    channels (two lanes ``j % 2``) and a last single channel (four lanes again);
    each result is added to the zeroed output, then the last ``K % 4`` terms,
    summed left to right, are added. Checked against ``np.dot`` bit for bit
    (tests/test_compiled.py); another BLAS kernel would need its own order.
    """
    ch: cython.Py_ssize_t = st.shape[0]
    k: cython.Py_ssize_t = st.shape[1]
    nb: cython.Py_ssize_t = k - k % 4
    pair: cython.Py_ssize_t = ch - ch % 4 if ch % 4 >= 2 else ch  # first channel of the pair
    c: cython.Py_ssize_t
    j: cython.Py_ssize_t
    s: cython.p_double
    d: cython.p_double
    gp: cython.p_double
    gn: cython.p_double
    p: cython.double
    x: cython.double
    v0: cython.double
    v1: cython.double
    v2: cython.double
    v3: cython.double
    l0: cython.double
    l1: cython.double
    l2: cython.double
    l3: cython.double
    y: cython.double
    for c in range(ch):
        s, d = cython.address(st[c, 0]), cython.address(decay[c, 0])
        gp, gn = cython.address(g_prev[c, 0]), cython.address(g_new[c, 0])
        p = prev[c]
        x = f[c]
        l0 = l1 = l2 = l3 = 0.0
        if pair <= c < pair + 2:
            for j in range(0, nb, 2):
                v0 = (s[j] * d[j] + gp[j] * p) + gn[j] * x
                v1 = (s[j + 1] * d[j + 1] + gp[j + 1] * p) + gn[j + 1] * x
                s[j] = v0
                s[j + 1] = v1
                l0 += v0
                l1 += v1
            y = 0.0 + (l0 + l1)
        else:
            for j in range(0, nb, 4):
                v0 = (s[j] * d[j] + gp[j] * p) + gn[j] * x
                v1 = (s[j + 1] * d[j + 1] + gp[j + 1] * p) + gn[j + 1] * x
                v2 = (s[j + 2] * d[j + 2] + gp[j + 2] * p) + gn[j + 2] * x
                v3 = (s[j + 3] * d[j + 3] + gp[j + 3] * p) + gn[j + 3] * x
                s[j] = v0
                s[j + 1] = v1
                s[j + 2] = v2
                s[j + 3] = v3
                l0 += v0
                l1 += v1
                l2 += v2
                l3 += v3
            y = 0.0 + ((l0 + l2) + (l1 + l3))
        for j in range(nb, k):
            s[j] = (s[j] * d[j] + gp[j] * p) + gn[j] * x
        if k - nb == 3:
            y = y + ((s[nb] + s[nb + 1]) + s[nb + 2])
        elif k - nb == 2:
            y = y + (s[nb] + s[nb + 1])
        elif k - nb == 1:
            y = y + s[nb]
        out[c] = y if ch > 1 else _ddot_sum(s, k)  # one channel: np.dot is a ddot


class FractionalIntegral(_SoeOperator):
    """Riemann-Liouville integral ``I^order`` from t = 0, order in (0, 1], product trapezoid.

    ``step(x)`` takes ``f(t_n)`` and returns ``I^order f(t_n)`` (0 at ``t = 0``).
    ``order = 1`` is the plain trapezoid integral (exact kernel, no memory limit).
    """

    @cython.annotation_typing(False)  # Python's types: user input is checked
    def __init__(
        self,
        order: float | Sequence[float],
        dt: float,
        channels: int = 1,
        *,
        tol: float = DEFAULT_TOL,
        t_max: float = DEFAULT_T_MAX,
        corrections: int = 0,
        exponent: float | Sequence[float] | None = None,
    ) -> None:
        self.order = _per_channel("order", order, channels)
        _check_range("order", self.order, 0.0, 1.0, hi_closed=True)
        self.dt, self.t_max, self.tol = _check_dt(dt, t_max, tol)
        self.channels = channels
        v = self.order
        rates, weights = _soe_bank(1.0 - v, self.dt, self.t_max, self.tol)
        z = rates * self.dt
        phi1, psi = _phi1_psi(z)
        decay = np.exp(-z)
        w = weights / np.array([math.gamma(x) for x in v])[:, None]
        self._decay = decay
        self._g_prev = w * self.dt * decay * psi  # weight of f_(n-1) in the new history
        self._g_new = w * self.dt * decay * (phi1 - psi)  # weight of f_n
        c = np.array([self.dt**x / math.gamma(x + 2.0) for x in v])
        self._c_prev = v * c  # local part: c (v f_(n-1) + f_n)
        self._c_new = c
        self._start_history(rates, weights, "integral", corrections, exponent)

    def _history(self) -> _IntegralHistory | None:
        """The compiled history update on this object's arrays; None when interpreted."""
        if self._kernel is None and self._kernel_ok and cython.compiled:
            self._kernel = _IntegralHistory(self)
        return self._kernel

    def _affine_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if self._n == 0:
            return np.zeros(self.channels), np.zeros(self.channels)
        if self._corr is not None:
            g_c, o_c = self._corr.affine(self._n)
            return self._c_new + g_c, self._c_prev * self._prev + self._hist + o_c
        return self._c_new, self._c_prev * self._prev + self._hist

    def affine(self, out: tuple[np.ndarray, np.ndarray] | None = None
               ) -> tuple[float | np.ndarray, float | np.ndarray]:
        """``(gain, offset)`` such that the next ``step(x)`` returns ``gain * x + offset``.

        ``out=(gain, offset)``: two float64 arrays of shape (channels,) to fill and
        return instead of new ones (a caller that needs them every step).
        """
        if out is not None:
            kern = self._history() if self._n > 0 and self._corr is None else None
            if kern is not None:
                kern.affine(out[0], out[1])
            else:
                gain, offset = self._affine_arrays()
                out[0][:] = gain
                out[1][:] = offset
            return out
        gain, offset = self._affine_arrays()
        if self.channels == 1:
            return float(gain[0]), float(offset[0])
        return gain.copy(), offset.copy()

    def _step_array(self, f: np.ndarray) -> np.ndarray:
        """Core step on a validated (channels,) array; returns the internal output buffer."""
        out = self._out
        if self._n == 0:
            out.fill(0.0)
        else:
            np.multiply(self._c_new, f, out=out)
            out += self._c_prev * self._prev
            out += self._hist
        if self._corr is not None:
            g_c, o_c = self._corr.affine(self._n)
            out += g_c * f + o_c
        self._advance(f)
        return out

    def advance(self, x: float | Sequence[float] | np.ndarray) -> None:
        """Take the sample at ``t_n`` into the memory without forming the output.

        Why: a caller that already has this step's output from :meth:`affine`
        (FORITSM's fused bank: ``gain * x + offset``) saves the output operations
        of a step; the next ``affine()`` or ``step()`` is at ``t_(n+1)``, as after
        ``step(x)``. Input as for ``step``, validated the same way.
        """
        kern = self._history() if self._corr is None else None
        if kern is not None and kern.take_vector(x, self._n):  # compiled, checked in C
            self._n += 1
            return
        f, _ = self._input(x)
        self._advance(f)

    def _advance(self, f: np.ndarray) -> None:
        """:meth:`advance` on a validated (channels,) array."""
        kern = self._history()
        if kern is not None and self._corr is None:
            kern.take(f, self._n)
            self._n += 1
            return
        if self._n > 0:
            st = self._state
            np.multiply(st, self._decay, out=st)
            np.multiply(self._g_prev, self._prev[:, None], out=self._tmp)
            st += self._tmp
            np.multiply(self._g_new, f[:, None], out=self._tmp)
            st += self._tmp
            np.dot(st, self._ones, out=self._hist)
            if self._n % _FLUSH_EVERY == 0:
                _flush_tiny(st)
        if self._corr is not None:
            self._corr.record(self._n, f)
        self._prev[:] = f
        self._n += 1


class FractionalFilter(_Operator):
    """The paper's fractional filter ``s^(lam-1) / (s^lam + T)`` (eq. 22/27/48).

    Output ``U`` of ``D^lam U + T U = D^(lam-1) e`` with zero initial state, input ``e``;
    lam in (0, 1], T >= 0. ``lam = 1`` is the first-order lag ``U' + T U = e``
    discretised by the trapezoid (Tustin) rule, which is how FORITSM reduces to
    Feng et al. 2014.
    """

    @cython.annotation_typing(False)  # Python's types: user input is checked
    def __init__(
        self,
        lam: float | Sequence[float],
        T: float | Sequence[float],
        dt: float,
        channels: int = 1,
        *,
        tol: float = DEFAULT_TOL,
        t_max: float = DEFAULT_T_MAX,
    ) -> None:
        self.lam = _per_channel("lam", lam, channels)
        _check_range("lam", self.lam, 0.0, 1.0, hi_closed=True)
        self.T = _per_channel("T", T, channels)
        if np.any(self.T < 0):
            raise ValueError(f"T must be >= 0, got {self.T[self.T < 0][0]:g}")
        self.dt, self.t_max, self.tol = _check_dt(dt, t_max, tol)
        self.channels = channels
        self._integral = FractionalIntegral(
            self.lam, self.dt, channels, tol=self.tol, t_max=self.t_max
        )
        self.n_exp = self._integral.n_exp
        self._j = np.zeros(channels)  # trapezoid I^1 e
        self._e_prev = np.zeros(channels)
        self._u = np.zeros(channels)
        self._n = 0

    def reset(self) -> None:
        """Forget all history (the next ``step`` is t = 0 again)."""
        self._integral.reset()
        self._j.fill(0.0)
        self._e_prev.fill(0.0)
        self._n = 0

    def step(self, x: float | Sequence[float] | np.ndarray) -> float | np.ndarray:
        """Take ``e(t_n)``, return ``U(t_n)``."""
        e, scalar = self._input(x)
        if self._n > 0:
            self._j += 0.5 * self.dt * (self._e_prev + e)
        gain, offset = self._integral._affine_arrays()
        # U_n + T (gain U_n + offset) = J_n
        u = self._u
        np.multiply(self.T, offset, out=u)
        np.subtract(self._j, u, out=u)
        u /= 1.0 + self.T * gain
        self._integral._step_array(u)
        self._e_prev[:] = e
        self._n += 1
        return self._output(u, scalar)
