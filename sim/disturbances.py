"""External disturbances ``D_x..D_ψ`` of eq. (49): typed, time-windowed entries.

A scenario lists entries; each has a ``type`` from the registry below, an
``axis`` (``x y z phi theta psi``), a window ``[start, end)`` (s; numbers or
small expressions of ``pi`` such as ``"5/7*pi"``; ``end`` may be omitted or
``inf``) and a ``kind``: ``acceleration`` (default, added as eq. 49 adds them),
``force`` (N, axes x y z, divided by m) or ``torque`` (N m, axes phi theta psi,
divided by J). The value on an axis is the sum of its active entries.

Types (new ones register with :func:`entry_type`; issue 6 adds more):

* ``sinusoids``: ``terms: [{amp, freq, phase: 0, fn: sin|cos}]`` →
  ``Σ amp·fn(freq·t + phase)``, freq in rad/s: eqs. (101)-(104) exactly;
* ``step``: ``value``, constant inside the window;
* ``ramp``: ``from`` (default 0) at ``start`` to ``to`` at ``end`` (finite),
  linear; ``hold: true`` keeps ``to`` after ``end``.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.errors import SimConfigError
from sim.vehicle import VehicleParams

AXES = ("x", "y", "z", "phi", "theta", "psi")
KINDS = ("acceleration", "force", "torque")
COMMON_KEYS = ("type", "axis", "kind", "start", "end", "label")

# --- a tiny safe evaluator for times and amplitudes ------------------------------

_NAMES = {"pi": math.pi, "inf": math.inf}
_BINOPS: dict[type, Callable[[float, float], float]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Pow: operator.pow,
}
_UNOPS: dict[type, Callable[[float], float]] = {ast.USub: operator.neg, ast.UAdd: operator.pos}


def _eval_node(node: ast.AST) -> float:
    if isinstance(node, ast.Expression):
        return _eval_node(node.body)
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id in _NAMES:
        return _NAMES[node.id]
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return _BINOPS[type(node.op)](_eval_node(node.left), _eval_node(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNOPS:
        return _UNOPS[type(node.op)](_eval_node(node.operand))
    raise ValueError("unsupported expression")


def eval_number(text: str) -> float:
    """``"5/7*pi"`` -> float: numbers, ``pi``, ``inf``, ``+ - * / **`` and parentheses only."""
    if len(text) > 100:
        raise ValueError("expression too long")
    try:
        value = _eval_node(ast.parse(text.strip(), mode="eval"))
    except (SyntaxError, ZeroDivisionError, OverflowError, TypeError) as exc:
        raise ValueError(str(exc)) from None
    if math.isnan(value):
        raise ValueError("not a number")
    return value


class _Fields:
    """Reads one entry's keys, naming ``source: path.key`` in every error."""

    def __init__(self, raw: Mapping[str, Any], where: str) -> None:
        self.raw, self.where = raw, where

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
                out = eval_number(value)
            except ValueError:
                raise self.fail(
                    key, "must be a number or an expression of pi such as '5/7*pi'", value
                ) from None
        else:
            raise self.fail(key, "must be a number", value)
        if math.isnan(out) or (finite and math.isinf(out)):
            raise self.fail(key, "must be a finite number", value)
        return out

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


# --- entry types ------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Window:
    """Common part of every entry: the axis, the window ``[start, end)`` and the scale to m/s²."""

    axis: int
    start: float
    end: float
    scale: float  # 1 for accelerations, 1/m for forces, 1/J for torques
    label: str


class Entry:
    """One disturbance entry; subclasses give the shape ``f(t)`` inside the window."""

    type_name = ""
    keys: tuple[str, ...] = ()

    def __init__(self, window: Window) -> None:
        self.window = window

    @classmethod
    def parse(cls, fields: _Fields, window: Window) -> Entry:
        raise NotImplementedError

    def shape(self, t: float) -> float:
        """Value at ``t`` inside the window, before scaling."""
        raise NotImplementedError

    def shape_array(self, t: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`shape` (plots, logs, margin checks)."""
        return np.array([self.shape(float(v)) for v in t])


ENTRY_TYPES: dict[str, type[Entry]] = {}


def entry_type(cls: type[Entry]) -> type[Entry]:
    """Class decorator: register an entry type under its ``type_name``."""
    ENTRY_TYPES[cls.type_name] = cls
    return cls


@entry_type
class Sinusoids(Entry):
    """``Σ amp·fn(freq·t + phase)`` (eqs. 101-104)."""

    type_name = "sinusoids"
    keys = ("terms",)
    term_keys = ("amp", "freq", "phase", "fn")

    def __init__(self, window: Window, terms: list[tuple[float, float, float, bool]]) -> None:
        super().__init__(window)
        # Cosine as a phase-shifted sine: one math call per term at run time.
        self.terms = [(a, w, ph + (math.pi / 2 if is_cos else 0.0)) for a, w, ph, is_cos in terms]

    @classmethod
    def parse(cls, fields: _Fields, window: Window) -> Entry:
        raw = fields.raw.get("terms")
        if not isinstance(raw, list) or not raw:
            raise fields.fail("terms", "must be a non-empty list of {amp, freq, phase, fn}", raw)
        terms = []
        for j, term in enumerate(raw):
            tf = _Fields(term if isinstance(term, dict) else {}, f"{fields.where}.terms[{j}]")
            if not isinstance(term, dict):
                raise SimConfigError(
                    f"{tf.where}: expected {{amp, freq, phase, fn}} (got {term!r})"
                )
            _check_keys(tf, cls.term_keys)
            fn = tf.choice("fn", ("sin", "cos"), "sin")
            amp, freq = tf.number("amp"), tf.number("freq")
            terms.append((amp, freq, tf.number("phase", 0.0), fn == "cos"))
        return cls(window, terms)

    def shape(self, t: float) -> float:
        sin = math.sin
        v = 0.0
        for a, w, ph in self.terms:  # a loop, not sum(generator): 3x cheaper for 2 terms
            v += a * sin(w * t + ph)
        return v

    def shape_array(self, t: np.ndarray) -> np.ndarray:
        return sum(a * np.sin(w * t + ph) for a, w, ph in self.terms)


@entry_type
class Step(Entry):
    """A constant ``value`` inside the window."""

    type_name = "step"
    keys = ("value",)

    def __init__(self, window: Window, value: float) -> None:
        super().__init__(window)
        self.value = value

    @classmethod
    def parse(cls, fields: _Fields, window: Window) -> Entry:
        return cls(window, fields.number("value"))

    def shape(self, t: float) -> float:
        return self.value

    def shape_array(self, t: np.ndarray) -> np.ndarray:
        return np.full_like(t, self.value, dtype=float)


@entry_type
class Ramp(Entry):
    """Linear from ``from`` at ``start`` to ``to`` at ``end``; ``hold`` keeps ``to`` after."""

    type_name = "ramp"
    keys = ("from", "to", "hold")

    def __init__(self, window: Window, v0: float, v1: float, end: float) -> None:
        super().__init__(window)
        self.v0, self.v1, self.ramp_end = v0, v1, end
        self.slope = (v1 - v0) / (end - window.start)

    @classmethod
    def parse(cls, fields: _Fields, window: Window) -> Entry:
        if math.isinf(window.end):
            raise fields.fail("end", "must be finite for a ramp", fields.raw.get("end"))
        v0, v1 = fields.number("from", 0.0), fields.number("to")
        end = window.end
        if fields.flag("hold", False):
            window = Window(window.axis, window.start, math.inf, window.scale, window.label)
        return cls(window, v0, v1, end)

    def shape(self, t: float) -> float:
        if t >= self.ramp_end:
            return self.v1
        return self.v0 + self.slope * (t - self.window.start)

    def shape_array(self, t: np.ndarray) -> np.ndarray:
        return np.where(t >= self.ramp_end, self.v1, self.v0 + self.slope * (t - self.window.start))


# --- the set ------------------------------------------------------------------------

class DisturbanceSet:
    """All entries of a scenario; :meth:`value` gives ``(D_x, D_y, D_z, D_φ, D_θ, D_ψ)``."""

    def __init__(self, entries: Sequence[Entry] = ()) -> None:
        self.entries = list(entries)
        self._edges = sorted({v for e in self.entries for v in (e.window.start, e.window.end)})
        self._lo, self._hi = math.inf, -math.inf  # empty: the first call refreshes
        self._active: list[tuple[int, float, Callable[[float], float]]] = []

    def __len__(self) -> int:
        return len(self.entries)

    def _refresh(self, t: float) -> None:
        """Active entries for the span between the window edges around ``t``."""
        self._active = [(e.window.axis, e.window.scale, e.shape) for e in self.entries
                        if e.window.start <= t < e.window.end]
        self._lo = max((v for v in self._edges if v <= t), default=-math.inf)
        self._hi = min((v for v in self._edges if v > t), default=math.inf)

    def value(self, t: float) -> tuple[float, float, float, float, float, float]:
        """Sum of the active entries at ``t`` (window ``[start, end)``), m/s² and rad/s²."""
        if not self._lo <= t < self._hi:
            self._refresh(t)
        out = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        for axis, scale, shape in self._active:
            out[axis] += scale * shape(t)
        return out[0], out[1], out[2], out[3], out[4], out[5]

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`value`: shape ``(len(t), 6)``."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 6))
        for e in self.entries:
            w = e.window
            active = (t >= w.start) & (t < w.end)
            out[:, w.axis] += np.where(active, w.scale * e.shape_array(t), 0.0)
        return out


def _check_keys(fields: _Fields, allowed: Sequence[str]) -> None:
    unknown = sorted(set(fields.raw) - set(allowed))
    if unknown:
        raise fields.fail(unknown[0], f"unknown key (expected one of {', '.join(allowed)})",
                          show=False)


def _scale(kind: str, axis: int, fields: _Fields, params: VehicleParams | None) -> float:
    if kind == "acceleration":
        return 1.0
    linear = axis < 3
    if (kind == "force") != linear:
        allowed = "x, y, z" if kind == "force" else "phi, theta, psi"
        raise fields.fail("kind", f"'{kind}' applies to axes {allowed} only", kind)
    if params is None:
        raise ValueError("force/torque disturbances need the vehicle's parameters")
    inertia = (params.Jxx, params.Jyy, params.Jzz)
    return 1.0 / (params.mass if linear else inertia[axis - 3])


def parse_entry(raw: Any, where: str, params: VehicleParams | None = None) -> Entry:
    """One entry; ``where`` is ``"<source>: disturbances[i]"`` for the messages."""
    if not isinstance(raw, dict):
        raise SimConfigError(f"{where}: expected a mapping with a 'type' (got {raw!r})")
    fields = _Fields(raw, where)
    kind_name = raw.get("type")
    cls = ENTRY_TYPES.get(kind_name) if isinstance(kind_name, str) else None
    if cls is None:
        raise fields.fail("type", f"must be one of {', '.join(sorted(ENTRY_TYPES))}",
                          raw.get("type"))
    _check_keys(fields, COMMON_KEYS + cls.keys)
    axis = AXES.index(fields.choice("axis", AXES))
    kind = fields.choice("kind", KINDS, "acceleration")
    start = fields.number("start", 0.0)
    end = fields.number("end", math.inf, finite=False)
    if end <= start:
        raise fields.fail("end", "must be greater than start", got=f"end={end:g}, start={start:g}")
    label = raw.get("label", "")
    if not isinstance(label, str):
        raise fields.fail("label", "must be a string", label)
    window = Window(axis, start, end, _scale(kind, axis, fields, params), label)
    return cls.parse(fields, window)


def parse_disturbances(entries: Any, source: str, params: VehicleParams | None = None,
                       path: str = "disturbances") -> DisturbanceSet:
    """Validate a list of entries (``None`` = none); errors name ``source`` and the key path.

    ``params`` is needed only for ``kind: force`` / ``torque`` entries.
    """
    if entries is None:
        return DisturbanceSet()
    if not isinstance(entries, list):
        raise SimConfigError(f"{source}: {path}: must be a list of entries (got {entries!r})")
    return DisturbanceSet(
        [parse_entry(raw, f"{source}: {path}[{i}]", params) for i, raw in enumerate(entries)]
    )
