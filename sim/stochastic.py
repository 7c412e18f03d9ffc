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
"""

from __future__ import annotations

import math

import numpy as np

_CHUNK = 1024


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


class SampledProcess:
    """``y(t)`` of a shaping filter on the grid ``t0 + k h``, deterministic per seed."""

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
        self._chunks: dict[int, list[float]] = {}
        self._next = 0  # the chunk the generator makes next

    def _make_chunk(self) -> None:
        """Samples ``k = c·1024 .. c·1024 + 1024`` (one overlap point for interpolation)."""
        n = self._ad.shape[0]
        noise = (self._rng.standard_normal((_CHUNK, n)) @ self._l.T).tolist()
        out = [0.0] * (_CHUNK + 1)
        if n == 1:  # plain floats: ~10x faster than numpy on 1- and 2-vectors
            a, c = float(self._ad[0, 0]), float(self._c[0])
            x = float(self._x[0])
            for i in range(_CHUNK):
                out[i] = c * x
                x = a * x + noise[i][0]
            out[_CHUNK] = c * x
            self._x = np.array([x])
        else:
            (a00, a01), (a10, a11) = self._ad.tolist()
            c0, c1 = self._c.tolist()
            x0, x1 = self._x.tolist()
            for i in range(_CHUNK):
                out[i] = c0 * x0 + c1 * x1
                n0, n1 = noise[i]
                x0, x1 = a00 * x0 + a01 * x1 + n0, a10 * x0 + a11 * x1 + n1
            out[_CHUNK] = c0 * x0 + c1 * x1
            self._x = np.array([x0, x1])
        self._chunks[self._next] = out
        self._chunks.pop(self._next - 2, None)  # keep two: reads move forward
        self._next += 1

    def value(self, t: float) -> float:
        """``y(t)`` for ``t ≥ t0``, linear between grid points."""
        u = (t - self.t0) / self.h
        if u < 0.0:
            u = 0.0
        k = int(u)
        c, i = divmod(k, _CHUNK)
        chunk = self._chunks.get(c)
        if chunk is None:
            if c < self._next:  # before what is kept: start again from the seed
                self._restart()
            while self._next <= c:
                self._make_chunk()
            chunk = self._chunks[c]
        f = u - k
        return chunk[i] + f * (chunk[i + 1] - chunk[i])


def _chol(q: np.ndarray) -> np.ndarray:
    """Cholesky factor of a symmetric PSD matrix (eigen-decomposition if it is singular)."""
    try:
        return np.linalg.cholesky(q)
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(q)
        return v @ np.diag(np.sqrt(np.clip(w, 0.0, None)))
