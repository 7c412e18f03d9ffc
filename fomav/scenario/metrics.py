"""Scores of a flight: ISE, IAE, ITAE, RMS, max per axis, IADU, effort, settling, σ, landing.

Definitions (``docs/metrics.md`` is the reference): errors are ``e = y - y_d``
sampled at the control steps ``t_k``; for ``φ, θ`` the targets are the outer
loop's ``φ_d, θ_d``, for ``ψ`` the reference ``ψ_d`` (wrapped to ``[-π, π)``).
Integrals use the trapezoid rule over the samples; IADU sums absolute
differences between consecutive control steps. Works on any :class:`RunResult`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from fomav.scenario.result import RunResult
from fomav.scenario.schema import AXES, AirborneSpec, Criteria, LandingSpec

SETTLING_BAND = 0.05  # m: |p - p_d| must stay within this for the rest of the run
SIGMA_SKIP = 1.0  # s: max |σ| and attitude error are taken after this (initial transient)
LANDED_Z = 0.05  # m above the ground (z = 0): on the ground
LANDED_SPEED = 0.2  # m/s: and at rest


def trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    """∫ y dt by the trapezoid rule (0 for fewer than two samples)."""
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def ise(t: np.ndarray, e: np.ndarray) -> float:
    """Integral of the squared error, ``∫ e² dt``."""
    return trapezoid(e * e, t)


def iae(t: np.ndarray, e: np.ndarray) -> float:
    """Integral of the absolute error, ``∫ |e| dt``."""
    return trapezoid(np.abs(e), t)


def itae(t: np.ndarray, e: np.ndarray) -> float:
    """Integral of time times absolute error, ``∫ t |e| dt``."""
    return trapezoid(t * np.abs(e), t)


def iadu(u: np.ndarray) -> float:
    """``Σ_k Σ_j |u_j,k - u_j,k-1|`` over control steps (and columns, if 2-D)."""
    if len(u) < 2:
        return 0.0
    return float(np.sum(np.abs(np.diff(u, axis=0))))


def settling_time(t: np.ndarray, err: np.ndarray, band: float = SETTLING_BAND) -> float | None:
    """First time after which ``err <= band`` for the rest of the run; None if never."""
    outside = np.flatnonzero(~(err <= band))  # NaN counts as outside
    if len(outside) == 0:
        return float(t[0]) if len(t) else None
    last = outside[-1]
    return None if last + 1 >= len(t) else float(t[last + 1])


def event_metrics(t: np.ndarray, err: np.ndarray, events: list[dict[str, Any]],
                  end: float, band: float = SETTLING_BAND) -> list[dict[str, Any]]:
    """After each event (:mod:`fomav.scenario.events`), up to the next one or ``end``: the
    peak position error and when, the recovery time (from the event until the error is
    within ``band`` for the rest of the window; None: did not recover), the RMS error.

    ``err`` is the position error norm, NaN where nothing was tracked. An event the run
    never reached (it ended early) has no window and is left out.
    """
    out = []
    for i, ev in enumerate(events):
        t0 = float(ev["t"])
        t1 = float(events[i + 1]["t"]) if i + 1 < len(events) else end
        sel = (t >= t0) & (t < t1)
        if not sel.any():
            continue
        tw, w = t[sel], err[sel]
        peak = _nanmax(w)
        at = float(tw[np.nanargmax(w)]) if math.isfinite(peak) else None
        back = settling_time(tw, w, band)
        out.append({"t": t0, "label": ev["label"], "until": t1, "peak_error": peak,
                    "peak_at": at, "recovery_time": None if back is None else back - t0,
                    "rms_error": _rms(w), "band": band})
    return out


def landed_at(t: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> float | None:
    """Start of the final stretch on the ground (z <= 5 cm, |v| <= 0.2 m/s); None if airborne."""
    on = (pos[:, 2] <= LANDED_Z) & (np.linalg.norm(vel, axis=1) <= LANDED_SPEED)
    if len(t) == 0 or not on[-1]:
        return None
    off = np.flatnonzero(~on)
    return float(t[off[-1] + 1]) if len(off) else float(t[0])


def tracking_errors(r: RunResult) -> np.ndarray:
    """(N, 6) errors ``x, y, z, φ, θ, ψ`` as defined in the module docstring.

    Rows where the controller did not run (disarmed, idle on the ground, no
    estimate yet: no attitude target) are NaN: nothing was being tracked there.
    """
    e = np.empty((len(r), 6))
    e[:, :3] = r.pos - r.ref_pos
    e[:, 3:5] = r.euler[:, :2] - r.att_target[:, :2]
    e[:, 5] = (r.euler[:, 2] - r.ref_yaw + math.pi) % (2 * math.pi) - math.pi
    idle = ~np.isfinite(r.att_target[:, :2]).all(axis=1)
    e[idle] = np.nan
    return e


def sigma_channels(r: RunResult) -> dict[str, np.ndarray]:
    """The controller's sliding variables: internals named ``sigma_*``."""
    return {k: v for k, v in r.internals.items() if k.startswith("sigma_")}


@dataclass
class Metrics:
    """All scores of one run; ``to_dict`` is what ``--json`` prints."""

    ise: dict[str, float]
    iae: dict[str, float]
    itae: dict[str, float]
    rms: dict[str, float]
    max_error: dict[str, float]
    iadu_thrust: float
    iadu_torque: float
    iadu_torque_axes: dict[str, float]
    position_rms: float
    position_max: float
    attitude_max_after_1s: float
    settling_time: float | None
    settling_band: float
    sigma_max_after_1s: float | None
    sigma_max_per_channel: dict[str, float] = field(default_factory=dict)
    thrust_rms: float = float("nan")
    torque_rms: float = float("nan")
    altitude_min: float = float("nan")
    landed_at: float | None = None
    landing_xy: tuple[float, float] | None = None
    duration_flown: float = 0.0
    diverged: bool = False
    diverged_at: float | None = None
    events: list[dict[str, Any]] = field(default_factory=list)  # event_metrics()

    def to_dict(self) -> dict[str, Any]:
        return json_safe(asdict(self))


def json_safe(value: Any) -> Any:
    """JSON has no NaN/inf: replace them with None, recursively."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _nanmax(a: np.ndarray) -> float:
    if a.size == 0 or np.all(np.isnan(a)):
        return float("nan")
    return float(np.nanmax(a))


def _nanmin(a: np.ndarray) -> float:
    return -_nanmax(-a)


def _rms(a: np.ndarray) -> float:
    """RMS over the finite samples (NaN: nothing tracked there); NaN if there are none."""
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")


def compute_metrics(r: RunResult, settling_band: float = SETTLING_BAND) -> Metrics:
    """Score a run (see the module docstring and ``docs/metrics.md``)."""
    t = r.t
    e_nan = tracking_errors(r)
    e = np.nan_to_num(e_nan)  # integrals: no error while nothing is tracked
    pos_err_nan = np.sqrt(np.sum(e_nan[:, :3] ** 2, axis=1))
    pos_err = np.nan_to_num(pos_err_nan)
    late = t >= SIGMA_SKIP
    sigmas = sigma_channels(r)
    sigma_max = {k: _nanmax(np.abs(v[late])) for k, v in sigmas.items()}
    landed = landed_at(t, r.pos, r.vel)
    flown = float(t[-1] + r.dt) if len(t) > 1 else 0.0
    return Metrics(
        ise={a: ise(t, e[:, i]) for i, a in enumerate(AXES)},
        iae={a: iae(t, e[:, i]) for i, a in enumerate(AXES)},
        itae={a: itae(t, e[:, i]) for i, a in enumerate(AXES)},
        rms={a: _rms(e_nan[:, i]) for i, a in enumerate(AXES)},
        max_error={a: _nanmax(np.abs(e_nan[:, i])) for i, a in enumerate(AXES)},
        iadu_thrust=iadu(r.thrust),
        iadu_torque=iadu(r.torque),
        iadu_torque_axes={a: iadu(r.torque[:, i]) for i, a in enumerate(AXES[3:])},
        position_rms=_rms(pos_err_nan),
        position_max=_nanmax(pos_err_nan),
        attitude_max_after_1s=_nanmax(np.abs(e_nan[late, 3:])),
        settling_time=settling_time(t, pos_err, settling_band),
        settling_band=settling_band,
        sigma_max_after_1s=max(sigma_max.values()) if sigma_max else None,
        sigma_max_per_channel=sigma_max,
        thrust_rms=_rms(r.thrust),
        torque_rms=_rms(np.linalg.norm(r.torque, axis=1)) if len(t) else float("nan"),
        altitude_min=_nanmin(r.pos[:, 2]),
        landed_at=landed,
        landing_xy=(float(r.pos[-1, 0]), float(r.pos[-1, 1])) if landed is not None else None,
        duration_flown=flown,
        diverged=r.diverged_at is not None,
        diverged_at=r.diverged_at,
        events=event_metrics(t, pos_err_nan, r.meta.get("events") or [], flown,
                             settling_band),
    )


# --- criteria -----------------------------------------------------------------------

@dataclass(frozen=True)
class CriterionResult:
    name: str
    value: float | None
    limit: float
    passed: bool


_LIMIT_METRIC = {
    "max_position_rms": "position_rms",
    "max_position_error": "position_max",
    "max_settling_time": "settling_time",
    "max_attitude_error": "attitude_max_after_1s",
    "max_iadu_thrust": "iadu_thrust",
    "max_iadu_torque": "iadu_torque",
    "max_sigma": "sigma_max_after_1s",
    "max_thrust_rms": "thrust_rms",
    "max_torque_rms": "torque_rms",
}


def check_criteria(m: Metrics, criteria: Criteria,
                   r: RunResult | None = None) -> list[CriterionResult]:
    """Each limit of the scenario against the metrics; a lost vehicle always fails.

    A missing value (no σ, never settled, NaN) fails its limit. ``stays_airborne``
    and ``lands_within`` need the run's series ``r`` (windows, landing point). A run
    whose controller gave a command the stack could not fly (``r.meta
    ["controller_fault"]``, :mod:`fomav.control.check`) fails ``controller_output``
    and every other criterion with it: what it flew says nothing of the controller.
    """
    results = [CriterionResult("no_divergence", m.diverged_at, 0.0, not m.diverged)]
    fault = r.meta.get("controller_fault") if r is not None else None
    if fault:
        results.append(CriterionResult("controller_output", m.duration_flown, 0.0, False))
    for name, limit in criteria.limits.items():
        value = getattr(m, _LIMIT_METRIC[name])
        ok = value is not None and math.isfinite(value) and value <= limit
        results.append(CriterionResult(name, value, limit, ok))
    for kind, axes in criteria.per_axis.items():
        for axis, limit in axes.items():
            value = getattr(m, kind)[axis]
            ok = math.isfinite(value) and value <= limit
            results.append(CriterionResult(f"{kind}.{axis}", value, limit, ok))
    if criteria.stays_airborne is not None and r is not None:
        results.append(_airborne(r, criteria.stays_airborne))
    if criteria.lands_within is not None and r is not None:
        results += _landing(m, r, criteria.lands_within)
    if fault:
        results = [replace(c, passed=False) for c in results]
    return results


def _airborne(r: RunResult, spec: AirborneSpec) -> CriterionResult:
    """Lowest altitude in the window against ``min_altitude`` (a lower limit)."""
    w = (r.t >= spec.start) & (r.t < spec.end)
    low = _nanmin(r.pos[w, 2]) if w.any() else float("nan")
    ok = math.isfinite(low) and low >= spec.min_altitude and r.diverged_at is None
    return CriterionResult("stays_airborne", low, spec.min_altitude, ok)


def _landing(m: Metrics, r: RunResult, spec: LandingSpec) -> list[CriterionResult]:
    """Landed (and stayed down) by ``time``; within ``distance`` of the landing point."""
    t = m.landed_at
    out = [CriterionResult("lands_within.time", t, spec.time, t is not None and t <= spec.time)]
    if spec.distance is not None:
        at = spec.at if spec.at is not None else (
            (float(r.ref_pos[-1, 0]), float(r.ref_pos[-1, 1])) if len(r) else (0.0, 0.0))
        d = math.dist(m.landing_xy, at) if m.landing_xy is not None else None
        out.append(CriterionResult("lands_within.distance", d, spec.distance,
                                   d is not None and d <= spec.distance))
    return out
