"""Sum-of-exponentials (SOE) approximation of the power kernel ``t^(-beta)``.

Why: a fractional operator's memory integral with the exact kernel costs O(n) per
step. Replacing the kernel on ``[delta, t_max]`` by ``sum_j w_j exp(-s_j t)`` with a
uniform *relative* error ``tol`` turns the memory into ``len(s)`` exponentially
decaying states, each updated by one recurrence per step (O(1) work and memory).

Construction (ours, in the spirit of Jiang, Zhang, Zhang & Zhang, Commun. Comput.
Phys. 21(3), 2017, who use Gauss-Jacobi plus dyadic Gauss-Legendre instead):

1. ``t^(-beta) = 1/Gamma(beta) * int_R exp(beta x - t e^x) dx`` (substitute
   ``s = e^x`` in the Gamma integral). The trapezoid rule with step ``h`` in ``x``
   has a relative error independent of ``t`` (Poisson summation):
   ``2 sum_k |Gamma(beta + 2 pi i k/h)| / Gamma(beta)``; ``h`` is chosen to make it
   ``<= tol/4``.
2. The grid is cut on the left where the omitted mass is ``<= tol/4 * t_max^(-beta)``
   and on the right where the omitted nodes sum to ``<= tol/4 * delta^(-beta)`` at
   ``t = delta`` (they only decay faster for larger ``t``).
3. The many slow nodes (``s_j < c/t_max``), which all look alike on ``[delta, t_max]``,
   are compressed into a few nodes: the Gauss rule of their discrete measure
   (Lanczos on ``diag(s_j)`` started from ``sqrt(w_j)``), exact for polynomials of
   degree ``2m-1`` in ``s``. The number ``m`` grows until the measured error is met.
4. The result is checked on a dense log grid of ``[delta, t_max]``; ``ValueError``
   if ``tol`` is not met (e.g. ``tol`` below what float64 can reach).

The construction costs ~2-3 ms a kernel (FORITSM's bank needs five: a tenth of an
in-process run's fixed cost and of the FC's start-up), so each kernel is also kept on
disk, its bits exact (``float.hex``), under ``$FOMAV_CACHE_DIR`` or
``$XDG_CACHE_HOME/fomav`` (``~/.cache/fomav``), in a folder named after this file's
size and modification time: an edited construction never reads an older one's
kernels. A missing, unreadable or corrupt entry is built again (and written if the
folder is writable); the cache never changes a result. Each clone or edit makes a new
folder; when one is made, the other versions' folders left untouched for
:data:`CACHE_KEEP_S` (a week) are removed.
"""

from __future__ import annotations

import cmath
import json
import math
import os
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path

import numpy as np

_SLOW = 4.0  # nodes with s * t_max < _SLOW are compressed into a Gauss rule
# Stirling series coefficients B_2k / (2k (2k - 1)), k = 1..6
_STIRLING = (1 / 12, -1 / 360, 1 / 1260, -1 / 1680, 1 / 1188, -691 / 360360)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def log_abs_gamma(z: complex) -> float:
    """``log |Γ(z)|`` for ``Re z > 0``: the recurrence up to ``Re z >= 10``, then Stirling.

    Here rather than scipy.special so that the flight controller starts without
    importing scipy (0.2 s of its start-up); error below 1e-14 (tested against scipy).
    """
    shift = 0.0
    while z.real < 10.0:
        shift += math.log(abs(z))
        z += 1.0
    inv = 1.0 / z
    inv2 = inv * inv
    series = 0.0j
    for c in reversed(_STIRLING):
        series = series * inv2 + c
    return ((z - 0.5) * cmath.log(z) - z + _HALF_LOG_2PI + series * inv).real - shift


def _trapezoid_step(beta: float, tol: float) -> float:
    """Largest log-grid step ``h`` whose aliasing error (relative, uniform in t) is <= tol/4."""
    lg0 = math.lgamma(beta)
    h = 1.0
    while h > 1e-3:
        terms = (math.exp(log_abs_gamma(complex(beta, 2.0 * math.pi * k / h)) - lg0)
                 for k in range(1, 6))
        first = next(terms)
        # A float sum of positive terms is never below its first term: when that alone is
        # too large, so is the sum (the same h as summing all five, ~4x fewer Gammas).
        if 2.0 * first <= tol / 4.0 and 2.0 * sum(terms, first) <= tol / 4.0:
            return h
        h *= 0.97
    raise ValueError(f"SOE: cannot reach tol={tol:g} for beta={beta:g}")


def _gauss_rules(s: np.ndarray, w: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """The m-point Gauss rules of the discrete measure sum w_j delta(s_j), m = 1, 2, ...

    One Lanczos run (full reorthogonalisation): the m-th rule is built from its first
    m steps, bit for bit what a run of m steps gives, so trying m = 2, 3, ... costs one
    run, not one each. Once the recurrence breaks down, every further rule is the last.
    """
    scale = s.max()
    a = s / scale
    mass = w.sum()
    q = np.sqrt(w / mass)
    basis = [q]
    alpha: list[float] = []
    betas: list[float] = []
    q_prev = np.zeros_like(q)
    b_prev = 0.0
    while True:
        v = a * basis[-1] - b_prev * q_prev
        al = float(basis[-1] @ v)
        v -= al * basis[-1]
        for u in basis:  # full reorthogonalisation: the measure spans many decades
            v -= (u @ v) * u
        alpha.append(al)
        jac = np.diag(alpha) + np.diag(betas, 1) + np.diag(betas, -1)
        theta, vecs = np.linalg.eigh(jac)
        rule = theta * scale, mass * vecs[0] ** 2
        yield rule
        b = float(np.linalg.norm(v))
        if b < 1e-300:
            while True:
                yield rule
        betas.append(b)
        q_prev, b_prev = basis[-1], b
        basis.append(v / b)


def soe_error(s: np.ndarray, w: np.ndarray, beta: float, t: np.ndarray) -> float:
    """Max relative error of the SOE against ``t^(-beta)`` at the points ``t``."""
    z = np.outer(t, s)  # in place: one (len(t), len(s)) array, not three (3x faster, same bits)
    np.negative(z, out=z)
    np.exp(z, out=z)
    return float(np.max(np.abs((z @ w) * t**beta - 1.0)))


CACHE_ENV = "FOMAV_CACHE_DIR"
CACHE_KEEP_S = 7 * 86400.0  # s: another version's folder untouched this long goes


@lru_cache(maxsize=64)
def _soe_cached(beta: float, delta: float, t_max: float, tol: float) -> tuple[tuple, tuple]:
    """:func:`_soe_build`'s kernel, from this process's memory, the disk cache or built."""
    path = _cache_path(beta, delta, t_max, tol)
    kernel = _read_kernel(path) if path is not None else None
    if kernel is None:
        kernel = _soe_build(beta, delta, t_max, tol)
        if path is not None:
            _write_kernel(path, kernel)
    return kernel


def _cache_path(beta: float, delta: float, t_max: float, tol: float) -> Path | None:
    """Where the kernel of these arguments is kept (None: no place for a cache)."""
    root = os.environ.get(CACHE_ENV)
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                ".cache")
        root = os.path.join(base, "fomav")
    try:
        st = os.stat(__file__)
    except OSError:  # a frozen or zipped install: no source to date the construction by
        return None
    name = "_".join(x.hex() for x in (beta, delta, t_max, tol))
    return Path(root, f"soe-{st.st_size}-{st.st_mtime_ns}", f"{name}.json")


def _read_kernel(path: Path) -> tuple[tuple, tuple] | None:
    """The kept kernel, or None where there is none or it is not a kernel."""
    try:
        doc = json.loads(path.read_text())
        s = tuple(float.fromhex(x) for x in doc["s"])
        w = tuple(float.fromhex(x) for x in doc["w"])
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return None
    if not s or len(s) != len(w) or not all(math.isfinite(x) for x in s + w):
        return None
    return s, w


def _write_kernel(path: Path, kernel: tuple[tuple, tuple]) -> None:
    """Keep ``kernel`` at ``path`` (whole or not at all: written aside, then renamed)."""
    s, w = kernel
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        if not path.parent.is_dir():
            path.parent.mkdir(parents=True, exist_ok=True)
            _prune_versions(path.parent)
        tmp.write_text(json.dumps({"s": [x.hex() for x in s], "w": [x.hex() for x in w]}))
        os.replace(tmp, path)
    except OSError:  # a read-only home: the next process builds it again
        try:
            tmp.unlink()
        except OSError:
            pass


def _prune_versions(keep: Path) -> None:
    """Remove the other ``soe-*`` folders beside ``keep`` untouched for :data:`CACHE_KEEP_S`
    (a folder in use by an older clone is written again when it next builds a kernel)."""
    import shutil
    import time

    old = time.time() - CACHE_KEEP_S
    try:
        others = [d for d in keep.parent.glob("soe-*") if d != keep and d.is_dir()]
    except OSError:
        return
    for d in others:
        try:
            if d.stat().st_mtime < old:
                shutil.rmtree(d, ignore_errors=True)
        except OSError:
            pass


def _soe_build(beta: float, delta: float, t_max: float, tol: float) -> tuple[tuple, tuple]:
    """Steps 1-4 of the module doc: the kernel's rates and weights."""
    h = _trapezoid_step(beta, tol)
    lg = math.lgamma(beta)
    x_lo = (math.log(tol / 4.0) + math.lgamma(1.0 + beta)) / beta - math.log(t_max)
    x_hi = math.log(-math.log(tol * 1e-3) / delta) + 3.0
    x = np.arange(math.floor(x_lo / h), math.ceil(x_hi / h) + 1) * h
    s = np.exp(x)
    w = h * np.exp(beta * x - lg)
    # right cut: drop fast nodes whose total at t = delta is below tol/4 * delta^-beta
    at_delta = w * np.exp(-s * delta)
    tail = np.cumsum(at_delta[::-1])[::-1]
    keep = tail > tol / 4.0 * delta**-beta
    s, w = s[keep], w[keep]
    slow = s * t_max < _SLOW
    t_chk = np.geomspace(delta, t_max, 4000)
    t_quick = t_chk[::20]  # a twentieth of the check points: a lower bound of the error
    n_slow = int(slow.sum())
    rules = _gauss_rules(s[slow], w[slow]) if n_slow > 2 else None
    if rules is not None:
        next(rules)  # m = 1
    for m in range(2, 40):
        gs, gw = next(rules) if rules is not None and n_slow > m else (s[slow], w[slow])
        s_all = np.concatenate([gs, s[~slow]])
        w_all = np.concatenate([gw, w[~slow]])
        # Most m fail already at the quick points (the margin covers the last bits: the
        # products at a point may round differently in a smaller matrix): same m chosen.
        if soe_error(s_all, w_all, beta, t_quick) > tol * (1.0 + 1e-6):
            continue
        if soe_error(s_all, w_all, beta, t_chk) <= tol:
            return tuple(s_all), tuple(w_all)
    raise ValueError(f"SOE: tol={tol:g} not reached for beta={beta:g} on [{delta:g}, {t_max:g}]")


def soe_kernel(
    beta: float, delta: float, t_max: float, tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Rates ``s`` and weights ``w`` with ``|sum w e^(-s t) - t^-beta| <= tol t^-beta`` on
    ``[delta, t_max]``; ``beta = 0`` gives the exact single term (s = 0, w = 1)."""
    if not 0.0 <= beta < 1.0:
        raise ValueError(f"SOE: beta must be in [0, 1), got {beta!r}")
    if beta == 0.0:
        return np.zeros(1), np.ones(1)
    s, w = _soe_cached(float(beta), float(delta), float(t_max), float(tol))
    return np.array(s), np.array(w)
