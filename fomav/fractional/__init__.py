"""Caputo fractional operators, online, O(1) work and memory per step.

``CaputoDerivative(order, dt, channels=1)``, ``FractionalIntegral(order, dt, channels=1)``
and ``FractionalFilter(lam, T, dt, channels=1)`` each have ``step(x) -> y`` (first
sample is t = 0) and ``reset()``; the derivative and the integral take optional
Lubich-type starting corrections (``corrections=m``, ``exponent=``). See
docs/fractional.md for the discretisations.
"""

from .operators import CaputoDerivative, FractionalFilter, FractionalIntegral

__all__ = ["CaputoDerivative", "FractionalFilter", "FractionalIntegral"]
