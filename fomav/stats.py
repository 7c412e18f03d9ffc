"""Medians over seeds, their 95 % intervals, and the three-word verdict of a paired ratio.

The interval is the distribution-free one for a median (the sign-test, or
binomial order-statistic, interval): with ``n`` seeds sorted, ``[x_(k), x_(n-k+1)]``
with the largest ``k`` for which ``1 - 2 P(Bin(n, 1/2) <= k - 1) >= 0.95``. Its
coverage is at least 95 % for any distribution (``n = 20``: ``[x_(6), x_(15)]``,
95.9 %), it needs no random numbers (the same samples give the same interval,
bit for bit) and it uses only the order of the samples, so a lost vehicle can
score ``+inf`` without breaking it. Below 6 samples no such ``k`` exists and the
interval is unbounded: nothing can be decided from fewer than 6 seeds at 95 %.

A verdict compares a ratio ``FORITSM / other`` (lower is better for every metric
scored here) against 1: **holds** when the whole interval lies below 1 (FORITSM
lower on at least ``n - k + 1`` of ``n`` seeds: a one-sided sign test at 2.5 %),
**does not hold** when it lies at or above 1, **undecided** otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

LEVEL = 0.95
HOLDS, DOES_NOT_HOLD, UNDECIDED = "holds", "does not hold", "undecided"


def rank_k(n: int, level: float = LEVEL) -> int | None:
    """The 1-based order-statistic index ``k`` of the interval; None when ``n`` is too small."""
    alpha = 1.0 - level
    best = None
    tail = 0.0  # P(Bin(n, 1/2) <= k - 1)
    for k in range(1, n // 2 + 1):
        tail += math.comb(n, k - 1) / 2.0**n
        if 2.0 * tail > alpha + 1e-12:
            break
        best = k
    return best


def coverage(n: int, level: float = LEVEL) -> float | None:
    """The interval's exact coverage for a continuous distribution (None: unbounded)."""
    k = rank_k(n, level)
    if k is None:
        return None
    return 1.0 - 2.0 * sum(math.comb(n, i) for i in range(k)) / 2.0**n


@dataclass(frozen=True, slots=True)
class Estimate:
    """Median of ``n`` samples and its interval (``-inf``/``inf`` bounds: unbounded)."""

    median: float
    lo: float
    hi: float
    n: int

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.lo) or math.isfinite(self.hi)


def median_ci(samples: Sequence[float], level: float = LEVEL) -> Estimate:
    """Median and distribution-free interval of ``samples`` (NaNs dropped, ``inf`` kept)."""
    x = np.sort(np.asarray([s for s in samples if not math.isnan(s)], dtype=float))
    n = int(x.size)
    if n == 0:
        return Estimate(math.nan, -math.inf, math.inf, 0)
    med = float(np.median(x))
    k = rank_k(n, level)
    if k is None:
        return Estimate(med, -math.inf, math.inf, n)
    return Estimate(med, float(x[k - 1]), float(x[n - k]), n)


def paired_ratios(a: Sequence[float], b: Sequence[float]) -> list[float]:
    """``a_i / b_i`` per seed; a pair with no order (NaN, both infinite, ``0/0``) is dropped.

    ``+inf`` stands for "worse than any finite value" (a lost vehicle, a flight that
    never settled): ``inf / x = inf``, ``x / inf = 0``.
    """
    out = []
    for x, y in zip(a, b, strict=True):
        if math.isnan(x) or math.isnan(y) or (math.isinf(x) and math.isinf(y)):
            continue
        if y == 0.0:
            if x == 0.0:
                continue
            out.append(math.inf)
        else:
            out.append(x / y)
    return out


def verdict(est: Estimate) -> str:
    """The three words for a ratio ``FORITSM / other`` whose paper side is below 1."""
    if est.hi < 1.0:
        return HOLDS
    if est.lo >= 1.0:
        return DOES_NOT_HOLD
    return UNDECIDED


def all_of(verdicts: Sequence[str]) -> str:
    """A claim made of several (every axis): holds if all hold, does not if any does not."""
    if verdicts and all(v == HOLDS for v in verdicts):
        return HOLDS
    if any(v == DOES_NOT_HOLD for v in verdicts):
        return DOES_NOT_HOLD
    return UNDECIDED
