"""Seeded Gaussian processes sampled exactly on a grid, readable as a function of time.

The ``noise`` disturbance and the Dryden turbulence (sim/wind.py) are linear
shaping filters driven by white noise. A continuous filter ``ẋ = A x + B w``,
``y = C x`` (``w`` white, unit intensity) is sampled at the grid step ``h``
without approximation (Van Loan 1978): ``x_{k+1} = A_d x_k + L n_k`` with
``A_d = e^{A h}``, ``L Lᵀ = Q_d = ∫_0^h e^{A s} B Bᵀ e^{Aᵀ s} ds`` and ``n_k``
standard normal; the start is drawn from the stationary covariance ``P``
(``A P + P Aᵀ + B Bᵀ = 0``), so the statistics hold from the first sample.
Between grid points the value is interpolated linearly.

A sample path depends only on the seed and the filter, never on when or how
often it is read: the simulator's physics steps, the in-process loop and a
plot all see the same function of time. Samples are made 1024 at a time; a
read before the retained chunks restarts the generator from its seed.
Compiled with the per-step core (mavshared/compiled.py): :meth:`SampledProcess.value`
and the chunk recursion on C doubles.
"""

from __future__ import annotations

import math

import cython
import numpy as np

_CHUNK = 1024
_CHUNK_C = cython.declare(cython.long, _CHUNK)


def first_order(tau: float, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``σ √(2/τ)/(s + 1/τ)`` as ``(A, B, C)``: stationary std σ, correlation ``e^{−|τ'|/τ}``."""
    return np.array([[-1.0 / tau]]), np.array([[sigma * math.sqrt(2.0 / tau)]]), np.array([1.0])


def dryden_lateral(tau: float, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``K (1 + √3 τ s)/(1 + τ s)²`` with ``K`` such that the stationary std is σ.

    The MIL-F-8785C lateral/vertical Dryden form; its autocorrelation is
    ``σ² (1 − |τ'|/(2τ)) e^{−|τ'|/τ}``. Controllable canonical form of
    ``(√3 τ s + 1)/(τ² s² + 2 τ s + 1)``, gain fixed from the Lyapunov solution.
    """
    import scipy.linalg  # here, not at import: ~0.2 s the sim need not pay without these entries

    a = np.array([[0.0, 1.0], [-1.0 / tau**2, -2.0 / tau]])
    b = np.array([[0.0], [1.0]])
    c = np.array([1.0 / tau**2, math.sqrt(3.0) / tau])
    p = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
    gain = sigma / math.sqrt(float(c @ p @ c))
    return a, b * gain, c


@cython.final
@cython.cclass
class SampledProcess:
    """``y(t)`` of a shaping filter on the grid ``t0 + k h``, deterministic per seed."""

    h = cython.declare(cython.double, visibility="readonly")
    t0 = cython.declare(cython.double, visibility="readonly")
    _ad: object  # A_d (n x n), L, the stationary start's factor, C
    _l: object
    _p0: object
    _c: object
    _seed: object
    _rng: object
    _x: object  # the state after the last chunk made
    _chunks: dict  # chunk index -> its 1025 samples
    _next: cython.long  # the chunk the generator makes next
    _cur: list  # the chunk read last, and its index
    _cur_i: cython.long

    def __init__(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, h: float, t0: float,
                 seed: np.random.SeedSequence) -> None:
        import scipy.linalg

        n = a.shape[0]
        if n not in (1, 2):
            raise ValueError("shaping filters of order 1 or 2 only")
        # Van Loan: expm([[-A, B Bᵀ], [0, Aᵀ]] h) = [[., Φ⁻¹ Q_d], [0, Φᵀ]].
        m = np.zeros((2 * n, 2 * n))
        m[:n, :n], m[:n, n:], m[n:, n:] = -a, b @ b.T, a.T
        e = scipy.linalg.expm(m * h)
        ad = e[n:, n:].T
        qd = ad @ e[:n, n:]
        p = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
        self._ad = ad
        self._l = _chol(0.5 * (qd + qd.T))
        self._p0 = _chol(0.5 * (p + p.T))
        self._c = np.asarray(c, dtype=float)
        self.h, self.t0 = h, t0
        self._seed = seed
        self._restart()

    def _restart(self) -> None:
        self._rng = np.random.default_rng(self._seed)
        self._x = self._p0 @ self._rng.standard_normal(self._ad.shape[0])
        self._chunks = {}
        self._next = 0
        self._cur = None
        self._cur_i = -1

    def _make_chunk(self) -> None:
        """Samples ``k = c·1024 .. c·1024 + 1024`` (one overlap point for interpolation)."""
        n = self._ad.shape[0]
        noise: list = (self._rng.standard_normal((_CHUNK, n)) @ self._l.T).tolist()
        out: list = [0.0] * (_CHUNK + 1)
        i: cython.Py_ssize_t
        row: list
        a: cython.double
        c: cython.double
        x: cython.double
        n0: cython.double
        n1: cython.double
        if n == 1:  # plain floats: ~10x faster than numpy on 1- and 2-vectors
            a, c = float(self._ad[0, 0]), float(self._c[0])
            x = float(self._x[0])
            for i in range(_CHUNK_C):
                out[i] = c * x
                row = noise[i]
                n0 = row[0]
                x = a * x + n0
            out[_CHUNK_C] = c * x
            self._x = np.array([x])
        else:
            a00: cython.double
            a01: cython.double
            a10: cython.double
            a11: cython.double
            c0: cython.double
            c1: cython.double
            x0: cython.double
            x1: cython.double
            (a00, a01), (a10, a11) = self._ad.tolist()
            c0, c1 = self._c.tolist()
            x0, x1 = self._x.tolist()
            for i in range(_CHUNK_C):
                out[i] = c0 * x0 + c1 * x1
                row = noise[i]
                n0, n1 = row[0], row[1]
                x0, x1 = a00 * x0 + a01 * x1 + n0, a10 * x0 + a11 * x1 + n1
            out[_CHUNK_C] = c0 * x0 + c1 * x1
            self._x = np.array([x0, x1])
        self._chunks[self._next] = out
        self._chunks.pop(self._next - 2, None)  # keep two: reads move forward
        self._next += 1

    @cython.ccall
    def value(self, t: cython.double) -> cython.double:
        """``y(t)`` for ``t ≥ t0``, linear between grid points."""
        u: cython.double = (t - self.t0) / self.h
        if u < 0.0:
            u = 0.0
        if not u < 9.0e18:  # NaN or beyond a C integer: raise as int() does
            int(u)
            raise OverflowError(f"time {t!r} too far from t0")
        k: cython.long = cython.cast(cython.long, u)  # int(u): u >= 0
        c: cython.long = k // _CHUNK_C
        i: cython.long = k % _CHUNK_C
        chunk: list = self._cur
        if c != self._cur_i:
            chunk = self._chunks.get(c)
            if chunk is None:
                if c < self._next:  # before what is kept: start again from the seed
                    self._restart()
                while self._next <= c:
                    self._make_chunk()
                chunk = self._chunks[c]
            self._cur, self._cur_i = chunk, c
        f: cython.double = u - k
        y0: cython.double = chunk[i]
        y1: cython.double = chunk[i + 1]
        return y0 + f * (y1 - y0)


def _chol(q: np.ndarray) -> np.ndarray:
    """Cholesky factor of a symmetric PSD matrix (eigen-decomposition if it is singular)."""
    try:
        return np.linalg.cholesky(q)
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(q)
        return v @ np.diag(np.sqrt(np.clip(w, 0.0, None)))
