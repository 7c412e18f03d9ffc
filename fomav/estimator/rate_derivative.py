"""Filtered derivative of the gyro: the ``(φ̈, θ̈, ψ̈)`` FORITSM's attitude σ needs.

No sensor measures angular acceleration; the sliding variables of eqs.
(60)-(62) contain ``ë``. We differentiate the Euler rates by a backward
difference and low-pass it with a first-order lag of cutoff ``f_c``::

    y_k = y_{k-1} + a ((x_k − x_{k-1})/dt − y_{k-1}),   a = 1 − exp(−2π f_c dt)

i.e. ``s/(1 + s/ω_c)`` with a ZOH-exact pole. The default ``f_c = 30 Hz``
(lag ≈ 5 ms) sits above the attitude loop's bandwidth and the motor lag's
corner (1/(2π·15 ms) ≈ 10.6 Hz) and well below the 250 Hz Nyquist rate of a
500 Hz loop, where gyro noise, amplified by differentiation, lives.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

DEFAULT_CUTOFF_HZ = 30.0


class RateDerivative:
    """Per-channel filtered derivative; the first sample gives 0 (no history yet)."""

    def __init__(self, dt: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ, channels: int = 3) -> None:
        if dt <= 0 or cutoff_hz <= 0:
            raise ValueError("dt and cutoff_hz must be > 0")
        self.dt, self.cutoff_hz, self.n = dt, cutoff_hz, channels
        self._a = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)
        self.reset()

    def reset(self) -> None:
        self._prev: list[float] | None = None
        self._y = [0.0] * self.n

    def step(self, x: Sequence[float]) -> tuple[float, ...]:
        """New sample ``x`` (e.g. Euler rates, rad/s) -> filtered derivative (rad/s²)."""
        prev = self._prev
        if prev is None:
            self._prev = list(x)
            return tuple(self._y)
        a, inv_dt, y = self._a, 1.0 / self.dt, self._y
        for i in range(self.n):
            y[i] += a * ((x[i] - prev[i]) * inv_dt - y[i])
            prev[i] = x[i]
        return tuple(y)
