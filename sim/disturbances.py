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
  linear; ``hold: true`` keeps ``to`` after ``end``;
* ``impulse``: a rectangular pulse of ``width`` s from ``start``, given by its
  ``area`` (m/s, N s or N m s) or its ``peak``; ``end`` is ``start + width``;
* ``noise``: band-limited Gaussian noise, first-order Gauss-Markov with
  stationary std ``sigma`` and −3 dB ``bandwidth`` (Hz), seeded from the
  scenario seed and the entry's index (sim/stochastic.py).

The same list holds the world's other time-windowed entries, parsed by their
own modules and kept on the :class:`DisturbanceSet`: wind (``wind_constant``,
``wind_gust``, ``dryden``: sim/wind.py) and changes of the vehicle
(``payload_drop``, ``mass_change``, ``motor``: sim/events.py).
:meth:`DisturbanceSet.apply` is the one per-physics-step entry point that the
simulator and the in-process loop both call.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.errors import SimConfigError
from sim.fields import Fields
from sim.vehicle import VehicleParams

AXES = ("x", "y", "z", "phi", "theta", "psi")
KINDS = ("acceleration", "force", "torque")
COMMON_KEYS = ("type", "axis", "kind", "start", "end", "label")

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
    seeded = False  # draws from the scenario seed's stream (noise): runs differ by seed

    def __init__(self, window: Window) -> None:
        self.window = window

    @classmethod
    def parse(cls, fields: Fields, window: Window) -> Entry:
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
    def parse(cls, fields: Fields, window: Window) -> Entry:
        raw = fields.raw.get("terms")
        if not isinstance(raw, list) or not raw:
            raise fields.fail("terms", "must be a non-empty list of {amp, freq, phase, fn}", raw)
        terms = []
        for j, term in enumerate(raw):
            tf = Fields(term if isinstance(term, dict) else {}, f"{fields.where}.terms[{j}]")
            if not isinstance(term, dict):
                raise SimConfigError(
                    f"{tf.where}: expected {{amp, freq, phase, fn}} (got {term!r})"
                )
            tf.check_keys(cls.term_keys)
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
    def parse(cls, fields: Fields, window: Window) -> Entry:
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
    def parse(cls, fields: Fields, window: Window) -> Entry:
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


@entry_type
class Impulse(Step):
    """A rectangular pulse of ``width`` s from ``start``: ``area/width`` (or ``peak``) inside.

    A :class:`Step` whose window and value come from ``width`` and ``area``/``peak``.
    The plant holds ``D`` over each physics step, so the area is exact when
    ``start`` and ``width`` are multiples of the physics step.
    """

    type_name = "impulse"
    keys = ("area", "peak", "width")

    @classmethod
    def parse(cls, fields: Fields, window: Window) -> Entry:
        if "end" in fields.raw:
            raise fields.fail("end", "is start + width for an impulse; remove it", show=False)
        width = fields.number("width")
        if width <= 0.0:
            raise fields.fail("width", "must be > 0 s", fields.raw.get("width"))
        if ("area" in fields.raw) == ("peak" in fields.raw):
            raise fields.fail("area", "give exactly one of area (value × s) or peak",
                              show=False)
        value = fields.number("area") / width if "area" in fields.raw else fields.number("peak")
        window = Window(window.axis, window.start, window.start + width, window.scale,
                        window.label)
        return cls(window, value)


@entry_type
class Noise(Entry):
    """Band-limited Gaussian noise: ``σ √(2/τ)/(s + 1/τ)`` on white noise, ``τ = 1/(2π f_c)``.

    Stationary std ``sigma``, autocorrelation ``σ² e^{−|Δt|/τ}``, −3 dB at
    ``bandwidth`` Hz; stationary from ``start``; sampled exactly on a grid of
    ``min(1 ms, τ/10)`` and interpolated (sim/stochastic.py).
    """

    type_name = "noise"
    keys = ("sigma", "bandwidth")
    seeded = True

    def __init__(self, window: Window, sigma: float, bandwidth: float,
                 seed: np.random.SeedSequence) -> None:
        from sim.stochastic import SampledProcess, first_order

        super().__init__(window)
        self.sigma, self.bandwidth = sigma, bandwidth
        self.tau = 1.0 / (2.0 * math.pi * bandwidth)
        a, b, c = first_order(self.tau, sigma)
        self.process = SampledProcess(a, b, c, min(1e-3, self.tau / 10.0), window.start, seed)

    @classmethod
    def parse(cls, fields: Fields, window: Window) -> Entry:
        sigma, bandwidth = fields.number("sigma"), fields.number("bandwidth")
        if sigma < 0.0:
            raise fields.fail("sigma", "must be >= 0", fields.raw.get("sigma"))
        if not 0.0 < bandwidth <= 1000.0:
            raise fields.fail("bandwidth", "must be in (0, 1000] Hz", fields.raw.get("bandwidth"))
        seed = fields.seed if fields.seed is not None else np.random.SeedSequence(0)
        return cls(window, sigma, bandwidth, seed)

    def shape(self, t: float) -> float:
        return self.process.value(t)


# --- the set ------------------------------------------------------------------------

class DisturbanceSet:
    """All entries of a scenario; :meth:`value` gives ``(D_x, D_y, D_z, D_φ, D_θ, D_ψ)``.

    ``wind`` (a :class:`sim.wind.WindField`) and ``events`` (a
    :class:`sim.events.EventSchedule`) hold the list's other entries;
    :meth:`apply` combines all three for one physics step.
    """

    def __init__(self, entries: Sequence[Entry] = (), wind: Any = None,
                 events: Any = None) -> None:
        self.entries = list(entries)
        self.wind = wind
        self.events = events
        self._edges = sorted({v for e in self.entries for v in (e.window.start, e.window.end)})
        self._lo, self._hi = math.inf, -math.inf  # empty: the first call refreshes
        self._active: list[tuple[int, float, Callable[[float], float]]] = []

    @property
    def seeded(self) -> bool:
        """Whether the scenario seed changes what this set does (noise, Dryden entries)."""
        return (any(e.seeded for e in self.entries)
                or (self.wind is not None and self.wind.seeded))

    def __len__(self) -> int:
        """Entries of every kind (0: the world does nothing, callers may skip :meth:`apply`)."""
        return (len(self.entries) + (len(self.wind) if self.wind is not None else 0)
                + (len(self.events) if self.events is not None else 0))

    def apply(self, model: Any, t: float) -> tuple[float, float, float, float, float, float]:
        """What the world does over the physics step from ``t``: the one hook of both loops.

        Applies the vehicle changes due by ``t`` to ``model`` (mass, inertia,
        motors), sets ``model.wind``, and returns ``D`` including the wind's
        drag ``ϑ/m w`` (eq. 49's drag on the airspeed ``v − w``) for ``model.step``.
        """
        if self.events is not None:
            self.events.apply_due(model, t)
        d = self.value(t)
        if self.wind is None:
            return d
        w = self.wind.velocity(t)
        model.wind = w
        ax, ay, az = model.air_drag(w)
        return d[0] + ax, d[1] + ay, d[2] + az, d[3], d[4], d[5]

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


def _scale(kind: str, axis: int, fields: Fields, params: VehicleParams | None) -> float:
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


def parse_entry(raw: Any, where: str, params: VehicleParams | None = None,
                seed: np.random.SeedSequence | None = None) -> Entry:
    """One acceleration entry; ``where`` is ``"<source>: disturbances[i]"`` for the messages."""
    if not isinstance(raw, dict):
        raise SimConfigError(f"{where}: expected a mapping with a 'type' (got {raw!r})")
    fields = Fields(raw, where, seed)
    kind_name = raw.get("type")
    cls = ENTRY_TYPES.get(kind_name) if isinstance(kind_name, str) else None
    if cls is None:
        raise fields.fail("type", f"must be one of {', '.join(all_type_names())}",
                          raw.get("type"))
    fields.check_keys(COMMON_KEYS + cls.keys)
    axis = AXES.index(fields.choice("axis", AXES))
    kind = fields.choice("kind", KINDS, "acceleration")
    start, end = fields.window()
    label = raw.get("label", "")
    if not isinstance(label, str):
        raise fields.fail("label", "must be a string", label)
    window = Window(axis, start, end, _scale(kind, axis, fields, params), label)
    return cls.parse(fields, window)


def all_type_names() -> list[str]:
    """Every entry type the ``disturbances:`` list takes, sorted."""
    from sim import events, wind

    return sorted([*ENTRY_TYPES, *wind.WIND_TYPES, *events.EVENT_TYPES])


_SEED_TAG = 0xD157  # spawn key of the disturbance list's noise streams (sensors use others)


def parse_disturbances(entries: Any, source: str, params: VehicleParams | None = None,
                       path: str = "disturbances", seed: int = 0) -> DisturbanceSet:
    """Validate a list of entries (``None`` = none); errors name ``source`` and the key path.

    Acceleration entries, wind entries (sim/wind.py) and vehicle changes
    (sim/events.py) share the list. ``params`` is needed for ``kind: force`` /
    ``torque`` entries and checks vehicle changes against the vehicle; ``seed``
    (the scenario's) seeds the stochastic entries, entry ``i`` its own stream.
    """
    if entries is None:
        return DisturbanceSet()
    if not isinstance(entries, list):
        raise SimConfigError(f"{source}: {path}: must be a list of entries (got {entries!r})")
    if not entries:  # a world without disturbances loads neither wind nor vehicle changes
        return DisturbanceSet()
    from sim import events, wind

    forces: list[Entry] = []
    winds: list[wind.WindEntry] = []
    changes: list[events.VehicleChange] = []
    for i, raw in enumerate(entries):
        where = f"{source}: {path}[{i}]"
        stream = np.random.SeedSequence(seed, spawn_key=(_SEED_TAG, i))
        name = raw.get("type") if isinstance(raw, dict) else None
        if isinstance(name, str) and name in wind.WIND_TYPES:
            winds.append(wind.parse_wind(raw, where, stream))
        elif isinstance(name, str) and name in events.EVENT_TYPES:
            changes.append(events.parse_event(raw, where, params))
        else:
            forces.append(parse_entry(raw, where, params, stream))
    schedule = events.EventSchedule(changes, params, f"{source}: {path}") if changes else None
    return DisturbanceSet(forces, wind=wind.WindField(winds) if winds else None,
                          events=schedule)
