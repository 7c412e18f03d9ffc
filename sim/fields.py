"""Reading one typed, time-windowed entry of a scenario list, with one-line errors.

The simulator's lists (``disturbances``: forces, wind, vehicle changes;
``sensors.faults``) share the way their entries are read: every error names
``source: path[i].key``, what is expected and the value given, as a
:class:`~sim.errors.SimConfigError`. Numbers may be written as expressions
(:mod:`mavshared.expr`, the same as every other scenario number).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mavshared.expr import evaluate
from sim.errors import SimConfigError

EXPRESSION = "must be a number or an expression of pi such as '5/7*pi'"


def text_number(text: str) -> float:
    """A number written as text; ``ValueError(EXPRESSION)`` if it is none."""
    try:
        return evaluate(text)
    except ValueError:
        raise ValueError(EXPRESSION) from None


class Fields:
    """Reads one entry's keys, naming ``source: path.key`` in every error."""

    def __init__(self, raw: Mapping[str, Any], where: str,
                 seed: np.random.SeedSequence | None = None) -> None:
        self.raw, self.where = raw, where
        self.seed = seed  # the entry's own noise stream (stochastic entries)

    def fail(self, key: str, expected: str, value: Any = None, show: bool = True,
             got: str | None = None) -> SimConfigError:
        if got is None:
            got = f" (got {value!r})" if show else ""
        else:
            got = f" (got {got})"
        return SimConfigError(f"{self.where}.{key}: {expected}{got}")

    def number(self, key: str, default: float | None = None, finite: bool = True) -> float:
        if key not in self.raw:
            if default is None:
                raise SimConfigError(f"{self.where}.{key}: missing (expected a number)")
            return default
        value = self.raw[key]
        if isinstance(value, bool):
            raise self.fail(key, "must be a number", value)
        if isinstance(value, int | float):
            out = float(value)
        elif isinstance(value, str):
            try:
                out = text_number(value)
            except ValueError:
                raise self.fail(key, EXPRESSION, value) from None
        else:
            raise self.fail(key, "must be a number", value)
        if math.isnan(out) or (finite and math.isinf(out)):
            raise self.fail(key, "must be a finite number", value)
        return out

    def triple(self, key: str, expected: str,
               default: list[float] | None = None) -> tuple[float, float, float]:
        """``key: [a, b, c]``, three numbers (``key.0`` ... in the errors); else ``expected``."""
        v = self.raw.get(key, default)
        if not isinstance(v, list) or len(v) != 3:
            raise self.fail(key, expected, v)
        sub = Fields({str(i): x for i, x in enumerate(v)}, f"{self.where}.{key}")
        return (sub.number("0"), sub.number("1"), sub.number("2"))

    def choice(self, key: str, options: Sequence[str], default: str | None = None) -> str:
        value = self.raw.get(key, default)
        if value is None:
            raise SimConfigError(
                f"{self.where}.{key}: missing (expected one of {', '.join(options)})"
            )
        if value not in options:
            raise self.fail(key, f"must be one of {', '.join(options)}", value)
        return value

    def flag(self, key: str, default: bool) -> bool:
        value = self.raw.get(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, "must be true or false", value)
        return value

    def check_keys(self, allowed: Sequence[str]) -> None:
        """Every key is one of ``allowed`` (the first unknown one, sorted, is named)."""
        unknown = sorted(set(self.raw) - set(allowed))
        if unknown:
            raise self.fail(unknown[0], f"unknown key (expected one of {', '.join(allowed)})",
                            show=False)

    def window(self) -> tuple[float, float]:
        """``start`` (default 0) and ``end`` (default inf) of the entry, ``end > start``."""
        start = self.number("start", 0.0)
        end = self.number("end", math.inf, finite=False)
        if end <= start:
            raise self.fail("end", "must be greater than start",
                            got=f"end={end:g}, start={start:g}")
        return start, end
