"""Wind: the air's velocity over time, acting on the vehicle through eq. (49)'s drag.

Eq. (49)'s translational drag is linear in the velocity. With wind it acts on
the airspeed ``v − w`` (world NWU), ``−ϑ_x/m (ẋ − w_x)``, which is the drag of
the ground velocity plus the acceleration ``ϑ_x/m w_x``: the model adds that
term (:meth:`sim.model.Quadrotor.air_drag`, with the current mass), so wind
costs nothing in the RK4 stages and is exact for the linear drag.

Entries (in the scenario's ``disturbances:`` list, each time-windowed by
``start``/``end``; velocities in the paper's world frame NWU, m/s, the
direction the air moves; or ``speed`` + ``from`` in degrees clockwise from
north, where the wind blows from, as in a METAR). docs/model.md, "Wind",
states the formulas and their source:

* ``wind_constant``: ``velocity: [x, y, z]`` (or ``speed``, ``from``);
* ``wind_gust``: MIL-F-8785C's discrete "1 − cosine" gust,
  ``w = w_m/2 (1 − cos(π (t − start)/rise))`` for ``t − start < rise``, then
  ``w_m`` until ``end`` (``shape: mil``, the default); ``shape: bump`` rises and
  falls back over ``2·rise``. ``amplitude: [x, y, z]`` (or ``speed``, ``from``);
* ``dryden``: MIL-F-8785C low-altitude Dryden turbulence (``intensity: light |
  moderate | severe`` or ``w20`` = wind speed at 6 m (20 ft) in m/s;
  ``altitude`` m; ``from`` deg; ``airspeed`` m/s for the time scales ``L/V``,
  default the mean wind at the altitude; ``mean: true`` adds that mean wind),
  discretised exactly and seeded (sim/stochastic.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from mavshared import frames
from sim.errors import SimConfigError
from sim.fields import Fields
from sim.stochastic import SampledProcess, dryden_lateral, first_order

Vec3 = tuple[float, float, float]
COMMON_KEYS = ("type", "start", "end", "label")
FT = 0.3048  # m
KNOT = 0.514444  # m/s
W20_INTENSITY = {"light": 15 * KNOT, "moderate": 30 * KNOT, "severe": 45 * KNOT}
Z0_FT = 0.15  # surface roughness of MIL-F-8785C's mean-wind profile, Category C (terminal)


class WindEntry:
    """One windowed wind source; ``velocity(t)`` inside ``[start, end)``."""

    seeded = False  # draws from the scenario seed's stream (Dryden turbulence)

    def __init__(self, start: float, end: float, label: str) -> None:
        self.start, self.end, self.label = start, end, label

    def velocity(self, t: float) -> Vec3:
        raise NotImplementedError


def _direction(fields: Fields, key: str) -> Vec3:
    """``key: [x, y, z]`` NWU, or ``speed`` + ``from`` (deg, clockwise from north)."""
    if key in fields.raw:
        if "speed" in fields.raw or "from" in fields.raw:
            raise fields.fail(key, "give either a vector or speed and from, not both",
                              show=False)
        return fields.triple(key, "must be a list of 3 numbers [x, y, z] (NWU, m/s)")
    if "speed" not in fields.raw:
        raise SimConfigError(f"{fields.where}.{key}: missing (expected [x, y, z] in m/s, "
                             "or speed and from)")
    return horizontal(fields.number("speed"), fields.number("from", 0.0))


def horizontal(speed: float, from_deg: float) -> Vec3:
    """Wind of ``speed`` blowing from ``from_deg`` (clockwise from north) as NWU velocity."""
    to = math.radians(from_deg + 180.0)
    return frames.ned_to_paper((speed * math.cos(to), speed * math.sin(to), 0.0))


class Constant(WindEntry):
    def __init__(self, start: float, end: float, label: str, v: Vec3) -> None:
        super().__init__(start, end, label)
        self.v = v

    def velocity(self, t: float) -> Vec3:
        return self.v


class Gust(WindEntry):
    """MIL-F-8785C discrete gust ``w_m/2 (1 − cos(π x/d_m))``, here ``x/d_m = Δt/rise``."""

    def __init__(self, start: float, end: float, label: str, amp: Vec3, rise: float,
                 bump: bool) -> None:
        super().__init__(start, end, label)
        self.amp, self.rise, self.bump = amp, rise, bump

    def factor(self, t: float) -> float:
        u = (t - self.start) / self.rise
        if u >= (2.0 if self.bump else 1.0):
            return 0.0 if self.bump else 1.0
        return 0.5 * (1.0 - math.cos(math.pi * u))

    def velocity(self, t: float) -> Vec3:
        f = self.factor(t)
        a = self.amp
        return (f * a[0], f * a[1], f * a[2])


def dryden_parameters(w20: float, altitude: float) -> dict[str, float]:
    """MIL-F-8785C low altitude (h < 1000 ft): σ_u,v,w (m/s) and L_u,v,w (m).

    ``L_w = h``, ``L_u = L_v = h/(0.177 + 0.000823 h)^1.2``, ``σ_w = 0.1 W20``,
    ``σ_u = σ_v = σ_w/(0.177 + 0.000823 h)^0.4`` with h in ft, clamped to
    [10, 1000] ft as in common implementations (the formulas are fitted there).
    """
    h = min(max(altitude / FT, 10.0), 1000.0)
    k = 0.177 + 0.000823 * h
    sigma_w = 0.1 * w20
    sigma_uv = sigma_w / k**0.4
    l_uv = h / k**1.2 * FT
    return {"sigma_u": sigma_uv, "sigma_v": sigma_uv, "sigma_w": sigma_w,
            "L_u": l_uv, "L_v": l_uv, "L_w": h * FT}


def mean_wind(w20: float, altitude: float) -> float:
    """MIL-F-8785C mean wind profile ``W20 ln(h/z0)/ln(20/z0)``, z0 = 0.15 ft, h ≥ 10 ft."""
    h = max(altitude / FT, 10.0)
    return w20 * math.log(h / Z0_FT) / math.log(20.0 / Z0_FT)


class Dryden(WindEntry):
    """Dryden turbulence in wind axes (u along the mean wind, v to its left, w up) + mean.

    MIL-F-8785C spectra in spatial frequency Ω (rad/m):
    ``Φ_u = σ_u² (2 L_u/π)/(1 + (L_u Ω)²)``,
    ``Φ_v = σ_v² (L_v/π)(1 + 3 (L_v Ω)²)/(1 + (L_v Ω)²)²``, ``Φ_w`` likewise.
    Taylor's frozen field carried past the vehicle at ``V`` turns them into
    time with ``τ = L/V``: shaping filters ``1/(1 + τ_u s)`` and
    ``(1 + √3 τ s)/(1 + τ s)²`` scaled so the stationary std is σ
    (autocorrelations ``σ² e^{−|Δt|/τ}`` and ``σ² (1 − |Δt|/(2τ)) e^{−|Δt|/τ}``),
    each sampled exactly on a grid of ``min(10 ms, τ_min/20)``.
    """

    seeded = True

    def __init__(self, start: float, end: float, label: str, w20: float, altitude: float,
                 from_deg: float, airspeed: float | None, add_mean: bool,
                 seed: np.random.SeedSequence) -> None:
        super().__init__(start, end, label)
        self.w20, self.altitude = w20, altitude
        self.params = dryden_parameters(w20, altitude)
        self.mean_speed = mean_wind(w20, altitude)
        self.airspeed = airspeed if airspeed is not None else max(self.mean_speed, 1.0)
        p, v = self.params, self.airspeed
        self.tau = (p["L_u"] / v, p["L_v"] / v, p["L_w"] / v)
        h = min(0.01, min(self.tau) / 20.0)
        seeds = seed.spawn(3)
        shapes = (first_order(self.tau[0], p["sigma_u"]),
                  dryden_lateral(self.tau[1], p["sigma_v"]),
                  dryden_lateral(self.tau[2], p["sigma_w"]))
        self.axes = [SampledProcess(a, b, c, h, start, s) for (a, b, c), s in zip(shapes, seeds,
                                                                                    strict=True)]
        e_u = horizontal(1.0, from_deg)
        self.e_u, self.e_v = e_u, (-e_u[1], e_u[0], 0.0)  # v: e_u turned +90° about z (up)
        self.mean = tuple(self.mean_speed * c for c in e_u) if add_mean else (0.0, 0.0, 0.0)

    def turbulence(self, t: float) -> Vec3:
        """``(u, v, w)`` gust components in wind axes, m/s."""
        a = self.axes
        return a[0].value(t), a[1].value(t), a[2].value(t)

    def velocity(self, t: float) -> Vec3:
        u, v, w = self.turbulence(t)
        eu, ev, m = self.e_u, self.e_v, self.mean
        return (m[0] + u * eu[0] + v * ev[0], m[1] + u * eu[1] + v * ev[1], m[2] + w)


# --- parsing -------------------------------------------------------------------------------

def _constant(f: Fields, start: float, end: float, label: str,
              seed: np.random.SeedSequence) -> WindEntry:
    f.check_keys(COMMON_KEYS + ("velocity", "speed", "from"))
    return Constant(start, end, label, _direction(f, "velocity"))


def _gust(f: Fields, start: float, end: float, label: str,
          seed: np.random.SeedSequence) -> WindEntry:
    f.check_keys(COMMON_KEYS + ("amplitude", "speed", "from", "rise", "shape"))
    rise = f.number("rise")
    if rise <= 0.0:
        raise f.fail("rise", "must be > 0 s", f.raw.get("rise"))
    shape = f.choice("shape", ("mil", "bump"), "mil")
    return Gust(start, end, label, _direction(f, "amplitude"), rise, shape == "bump")


def _dryden(f: Fields, start: float, end: float, label: str,
            seed: np.random.SeedSequence) -> WindEntry:
    f.check_keys(COMMON_KEYS + ("intensity", "w20", "altitude", "from", "airspeed", "mean"))
    if ("intensity" in f.raw) == ("w20" in f.raw):
        raise f.fail("w20", "give exactly one of w20 (m/s at 6 m) or intensity "
                     "(light, moderate, severe)", show=False)
    if "intensity" in f.raw:
        w20 = W20_INTENSITY[f.choice("intensity", tuple(W20_INTENSITY))]
    else:
        w20 = f.number("w20")
        if w20 < 0.0:
            raise f.fail("w20", "must be >= 0 m/s", f.raw.get("w20"))
    altitude = f.number("altitude", 10.0)
    if not 0.0 < altitude <= 1000.0 * FT:
        raise f.fail("altitude", "must be in (0, 304.8] m (MIL-F-8785C low altitude)",
                     f.raw.get("altitude"))
    airspeed = None
    if "airspeed" in f.raw:
        airspeed = f.number("airspeed")
        if airspeed <= 0.0:
            raise f.fail("airspeed", "must be > 0 m/s", f.raw.get("airspeed"))
    return Dryden(start, end, label, w20, altitude, f.number("from", 0.0), airspeed,
                  f.flag("mean", True), seed)


# np.random quoted: evaluated here it would import numpy.random (~17 ms of CPU) into
# every process that reads a scenario, wind or not
WindParser = Callable[[Fields, float, float, str, "np.random.SeedSequence"], WindEntry]
WIND_TYPES: dict[str, WindParser] = {
    "wind_constant": _constant, "wind_gust": _gust, "dryden": _dryden,
}


def parse_wind(raw: dict, where: str, seed: np.random.SeedSequence) -> WindEntry:
    """One wind entry of the ``disturbances:`` list (``raw['type']`` in :data:`WIND_TYPES`)."""
    f = Fields(raw, where, seed)
    start, end = f.window()
    label = raw.get("label", "")
    if not isinstance(label, str):
        raise f.fail("label", "must be a string", label)
    return WIND_TYPES[raw["type"]](f, start, end, label, seed)


class WindField:
    """The sum of the active wind entries: ``velocity(t)`` in world NWU, m/s."""

    def __init__(self, entries: Sequence[WindEntry]) -> None:
        self.entries = list(entries)

    def __len__(self) -> int:
        return len(self.entries)

    @property
    def seeded(self) -> bool:
        """Whether the scenario seed changes this field (a Dryden entry)."""
        return any(e.seeded for e in self.entries)

    def velocity(self, t: float) -> Vec3:
        x = y = z = 0.0
        for e in self.entries:
            if e.start <= t < e.end:
                v = e.velocity(t)
                x += v[0]
                y += v[1]
                z += v[2]
        return x, y, z

    def sample(self, t: np.ndarray) -> np.ndarray:
        """``velocity`` at each time: shape ``(len(t), 3)`` (plots, logs, tests)."""
        return np.array([self.velocity(float(v)) for v in np.asarray(t, dtype=float)]
                        ).reshape(-1, 3)
