"""TEST REFERENCE ONLY: full-memory (O(n) per step, O(n^2) per run) fractional operators.

Why it exists: the online operators in ``operators.py`` use the same discretisations
(L1, product trapezoid) but a sum-of-exponentials kernel; these exact-weight
versions isolate the SOE error in tests. Grünwald-Letnikov is an independent
first-order scheme for cross-checks. Never use these in a control loop.
"""

from __future__ import annotations

import math

import numpy as np


def l1_caputo(u: np.ndarray, alpha: float, dt: float) -> np.ndarray:
    """Full L1 Caputo derivative of samples ``u[0..N]``:
    ``dt^-a/Gamma(2-a) sum_k b_(n-k) (u_k - u_(k-1))``, ``b_j = (j+1)^(1-a) - j^(1-a)``."""
    u = np.asarray(u, dtype=float)
    n = len(u)
    j = np.arange(n, dtype=float)
    b = (j + 1.0) ** (1.0 - alpha) - j ** (1.0 - alpha)
    du = np.diff(u)
    out = np.zeros(n)
    out[1:] = np.convolve(b, du)[: n - 1]
    return out * dt**-alpha / math.gamma(2.0 - alpha)


def pt_integral(f: np.ndarray, nu: float, dt: float) -> np.ndarray:
    """Full product-trapezoid Riemann-Liouville integral of samples ``f[0..N]`` (Diethelm):
    ``dt^v/Gamma(v+2) [c_n f_0 + sum_(k=1..n) a_(n-k) f_k]``."""
    f = np.asarray(f, dtype=float)
    n = len(f)
    j = np.arange(n, dtype=float)
    p = nu + 1.0
    a = np.ones(n)
    a[1:] = (j[1:] + 1.0) ** p - 2.0 * j[1:] ** p + (j[1:] - 1.0) ** p
    m = j[1:]
    c = (m - 1.0) ** p - (m - 1.0 - nu) * m**nu  # weight of f_0 at step n = m
    out = np.zeros(n)
    conv = np.convolve(a, f)[:n]  # sum_k a_(n-k) f_k for k = 0..n
    out[1:] = conv[1:] - a[1:] * f[0] + c * f[0]
    return out * dt**nu / math.gamma(nu + 2.0)


def gl_caputo(u: np.ndarray, alpha: float, dt: float) -> np.ndarray:
    """Grünwald-Letnikov Caputo derivative ``dt^-a sum_k g_k (u_(n-k) - u_0)`` (first order)."""
    u = np.asarray(u, dtype=float)
    n = len(u)
    g = np.ones(n)
    for k in range(1, n):
        g[k] = g[k - 1] * (1.0 - (alpha + 1.0) / k)
    return np.convolve(g, u - u[0])[:n] * dt**-alpha
