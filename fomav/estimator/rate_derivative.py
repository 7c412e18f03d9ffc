"""Filtered derivative of the gyro: the ``(φ̈, θ̈, ψ̈)`` FORITSM's attitude σ needs.

No sensor measures angular acceleration; the sliding variables of eqs.
(60)-(62) contain ``ë``. We differentiate the Euler rates by a backward
difference and low-pass it with a first-order lag of cutoff ``f_c``::

    y_k = y_{k-1} + a ((x_k − x_{k-1})/dt − y_{k-1}),   a = 1 − exp(−2π f_c dt)

i.e. ``s/(1 + s/ω_c)`` with a ZOH-exact pole. The default ``f_c = 30 Hz``
(lag ≈ 5 ms) sits above the attitude loop's bandwidth and the motor lag's
corner (1/(2π·15 ms) ≈ 10.6 Hz) and well below the 250 Hz Nyquist rate of a
500 Hz loop, where gyro noise, amplified by differentiation, lives. Part of the
per-step core (mavshared.compiled).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cython

DEFAULT_CUTOFF_HZ = 30.0


@cython.final
@cython.cclass
class RateDerivative:
    """Per-channel filtered derivative; the first sample gives 0 (no history yet)."""

    dt: cython.double  # readonly (rate_derivative.pxd)
    cutoff_hz: cython.double  # readonly (rate_derivative.pxd)
    n: cython.Py_ssize_t  # readonly (rate_derivative.pxd)
    _a: cython.double
    _prev: list  # None before the first sample
    _y: list

    @cython.annotation_typing(False)  # Python's types: the arguments are checked
    def __init__(self, dt: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ, channels: int = 3) -> None:
        if dt <= 0 or cutoff_hz <= 0:
            raise ValueError("dt and cutoff_hz must be > 0")
        self.dt, self.cutoff_hz, self.n = dt, cutoff_hz, channels
        self._a = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)
        self.reset()

    def reset(self) -> None:
        self._prev = None
        self._y = [0.0] * self.n

    @cython.ccall
    def step(self, x: Sequence[float]) -> tuple:
        """New sample ``x`` (e.g. Euler rates, rad/s) -> filtered derivative (rad/s²)."""
        prev: list = self._prev
        if prev is None:
            self._prev = list(x)
            return tuple(self._y)
        a: cython.double = self._a
        inv_dt: cython.double = 1.0 / self.dt
        y: list = self._y
        i: cython.Py_ssize_t
        xi: cython.double
        pi: cython.double
        yi: cython.double
        for i in range(self.n):
            xi, pi, yi = x[i], prev[i], y[i]
            y[i] = yi + a * ((xi - pi) * inv_dt - yi)
            prev[i] = x[i]
        return tuple(y)
